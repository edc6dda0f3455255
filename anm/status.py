"""Why a continuation stopped: one enum whose members carry the actionable message.

As diffrax's ``RESULTS``: every way a branch can end is a member here, with the message the CLI
prints and the HDF5 file stores (``branch.message``), and whether the branch is a success (the
CLI's exit code 0).  A member compares equal to its short code, so ``branch.status == "end"``
and files written before the enum read back unchanged.
"""

from __future__ import annotations

import enum


class Status(str, enum.Enum):
    """How a branch ended.  ``Status.END.message(parameter="omega", value=1.6)`` is its message."""

    END = ("end", "reached {parameter} = {value:.10g} (the end of the range)", True)
    START = ("start", "reached {parameter} = {value:.10g} (back at the start of the range)",
             True)
    MAX_STEPS = ("max_steps", "stopped after max_steps = {max_steps} steps", True)
    CLOSED = ("closed", "the branch returned to a point it had already passed near "
              "{parameter} = {value:.10g} (a closed loop: an isola, or a loop entered at a "
              "branch point); stopped after one turn", True)
    SINGULAR = ("singular", "the Jacobian is singular at {parameter} = {value:.10g} (a "
                "bifurcation point exactly on the step start?); the branch so far is kept: "
                "restart slightly beside this point or change `tolerance`", False)
    CORRECTION_FAILED = ("correction_failed", "Newton could not correct the step end near "
                         "{parameter} = {value:.10g}; the branch so far is kept: try a smaller "
                         "`tolerance` or a larger `order`", False)
    STEP_COLLAPSED = ("step_collapsed", "the step length collapsed to {length:.3g} near "
                      "{parameter} = {value:.10g} (a singular point?); the branch so far is "
                      "kept", False)
    OUT_OF_BOUNDS = ("out_of_bounds", "{unknown} reached a peak of {peak:.4g}, beyond its bound "
                     "{bound:.4g} ({why}), near {parameter} = {value:.10g}: the branch left its "
                     "bounds (a run-away?); "
                     "the branch so far is kept (if this is physical, raise `bounds` or "
                     "`bound_factor`)", False)
    LEFT_RANGE = ("left_range", "{unknown} reached {reached:.10g}, the end of its range "
                  "[{lo:g}, {hi:g}], at {parameter} = {value:.10g}: the curve ends there",
                  True)
    RESONANCE = ("resonance", "the Neimark-Sacker multipliers reached {which} near "
                 "{parameter} = {value:.10g}: a strong resonance, where the curve ends ({meets})",
                 True)
    UNDER_RESOLVED = ("under_resolved", "the estimated error reached {error:.2g} ({unknown}) "
                      "near {parameter} = {value:.10g}, above max_error = {max_error:g}: the "
                      "branch is under-resolved at H = {H} and stopped rather than winding on; "
                      "the branch so far is kept: raise `harmonics`", False)
    TORUS_UNRESOLVED = ("torus_unresolved", "the torus needs more than {H2} harmonics of "
                        "{frequency} near {parameter} = {value:.10g}: its highest ones carry "
                        "{tail:.2g} of the oscillation (limit {limit:g}); the branch so far is "
                        "kept: raise quasi_periodic.harmonics (a torus that keeps needing more "
                        "is breaking up: locking onto a periodic orbit, or chaos)", False)
    TORUS_RESONANCE = ("torus_resonance", "the steps collapsed near {parameter} = {value:.10g} "
                       "where the rotation number {frequency}/omega1 = {rho:.8f} is near "
                       "{p}/{q}: a resonance of the torus (inside its Arnold tongue, however "
                       "thin, the motion locks onto a periodic orbit of period {q} T_1; beside "
                       "it the torus goes on); the branch so far is kept: restart the torus "
                       "beyond it (a later start), or look with anm simulate", True)
    INTERRUPTED = ("interrupted", "interrupted {cause} after {steps} steps; the branch so far is "
                   "kept", False)
    ERROR = ("error", "stopped by an error after {steps} steps ({error}); the branch so far is "
             "kept", False)

    def __new__(cls, code: str, template: str, success: bool):
        member = str.__new__(cls, code)
        member._value_ = code
        member.template = template
        member.success = success
        return member

    def __str__(self) -> str:
        return self.value

    def __format__(self, spec: str) -> str:
        return format(self.value, spec)

    def message(self, **context) -> str:
        """The message with its placeholders (parameter, value, length, steps, ...) filled."""
        return self.template.format(**context)

    @classmethod
    def parse(cls, code) -> "Status":
        """The member of a short code (e.g. read from a file), or ValueError listing them."""
        try:
            return cls(str(code))
        except ValueError:
            raise ValueError(f"unknown branch status {code!r}; one of "
                             f"{', '.join(m.value for m in cls)}") from None
