"""Gear dynamics: geartrains from a description (thesis ch. 2-3).

::

    from anm import gears
    train = gears.load_train("systems/trains/table1_pair.yaml")
    m = gears.model(train)                  # the train's level; or "torsional"/"lateral"/"planar"
    branch = anm.continuation(m.system)     # smoothed form, harmonic balance + ANM
    ss = anm.timeint.steady_state(m.ode(), m.omega(3000))   # exact form, RK4

:mod:`anm.gears.spec` reads and checks descriptions, :mod:`anm.gears.model` assembles the
matrices and writes the equations, :mod:`anm.gears.exact` is the exact time-domain model;
:mod:`anm.gears.campbell` (Campbell diagram, critical speeds, mode shapes) and
:mod:`anm.gears.dynamic` (dynamic factor along a branch) are the NVH views.
"""

from ..system import register_loader
from .campbell import (Campbell, CriticalSpeed, Order, campbell, campbell_plot,
                       mode_shapes_plot)
from .dynamic import (DynamicFactor, dynamic_factor, dynamic_factor_of_state,
                      dynamic_factor_plot, mesh_forces, model_of_branch, static_mesh_forces)
from .model import GearModel, model
from .spec import Gear, Link, Mesh, Torque, Train, load_train, train_from_dict


def _system_of_train(data, *, source=None, text=None, lines=None):
    """The System of a geartrain description read as a system file (its equations generated
    at the description's level)."""
    return model(train_from_dict(data, source=source, text=text, lines=lines)).system


register_loader("gears", _system_of_train)

__all__ = ["Campbell", "CriticalSpeed", "DynamicFactor", "Gear", "GearModel", "Link", "Mesh",
           "Order", "Torque", "Train", "campbell", "campbell_plot", "dynamic_factor",
           "dynamic_factor_of_state", "dynamic_factor_plot", "load_train", "mesh_forces",
           "mode_shapes_plot", "model", "model_of_branch", "static_mesh_forces",
           "train_from_dict"]
