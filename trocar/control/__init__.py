"""Control laws: the paper's eq. (15) in both readings, and the laws that go beyond it."""

from trocar.control.decoupling import DecouplingLaw, DecouplingTerms
from trocar.control.law import ControlLaw, ControlOutput, Reference
from trocar.control.registry import LAWS, law_names, make_law, register_law

__all__ = [
    "LAWS",
    "ControlLaw",
    "ControlOutput",
    "DecouplingLaw",
    "DecouplingTerms",
    "Reference",
    "law_names",
    "make_law",
    "register_law",
]
