"""Gear dynamics: geartrains from a description (thesis ch. 2-3).

::

    from anm import gears
    train = gears.load_train("systems/trains/table1_pair.yaml")
    m = gears.model(train)                  # the train's level; or "torsional"/"lateral"/"planar"
    branch = anm.continuation(m.system)     # smoothed form, harmonic balance + ANM
    ss = anm.timeint.steady_state(m.ode(), m.omega(3000))   # exact form, RK4

:mod:`anm.gears.spec` reads and checks descriptions, :mod:`anm.gears.model` assembles the
matrices and writes the equations, :mod:`anm.gears.exact` is the exact time-domain model.
"""

from ..system import register_loader
from .model import GearModel, model
from .spec import Gear, Link, Mesh, Torque, Train, load_train, train_from_dict


def _system_of_train(data, *, source=None, text=None, lines=None):
    """The System of a geartrain description read as a system file (its equations generated
    at the description's level)."""
    return model(train_from_dict(data, source=source, text=text, lines=lines)).system


register_loader("gears", _system_of_train)

__all__ = ["Gear", "GearModel", "Link", "Mesh", "Torque", "Train", "load_train", "model",
           "train_from_dict"]
