"""Control laws: the paper's eq. (15) in both readings, and the laws that go beyond it."""

from trocar.control.law import ControlLaw, ControlOutput, Reference

__all__ = ["ControlLaw", "ControlOutput", "Reference"]
