"""The contact laws by name: what `[contact] normal_model` and `friction_model` may say.

A law is a branch of the contact kernel (kernels/hertz.py, `contact_force`), selected by an
integer code that the kernel module defines; an entry names that code, so that this module
stays light (the case models import it) and the kernel file alone fixes the numbers its
cached machine code was compiled with. Built in (docs/physics.md section 4):

    normal_model    hertz     Hertz with delta^(1/4) damping, e exact in head-on impacts
    friction_model  spring    Mindlin tangential spring with history, capped at mu |F_n|
                    sliding   Coulomb sliding friction, regularised at small slip

How to add a law: docs/architecture.md, "Add a contact law". Every registered law is run
by the contact tests (tests/physics/test_contact_laws.py).
"""

from __future__ import annotations

from dataclasses import dataclass

from edem_cli.registry import Registry


@dataclass(frozen=True)
class ContactLaw:
    """kernel_code: the name of the integer constant in kernels/hertz.py that selects the
    law's branch of contact_force; summary: one line for messages and docs."""

    kernel_code: str
    summary: str

    def code(self) -> int:
        """The kernel's code of this law (imports the kernel module)."""
        from edem_cli.kernels import hertz

        return int(getattr(hertz, self.kernel_code))


NORMAL_LAWS: Registry[ContactLaw] = Registry("normal contact law", "contact.normal_model")
FRICTION_LAWS: Registry[ContactLaw] = Registry("friction law", "contact.friction_model")

NORMAL_LAWS.register(
    "hertz", ContactLaw("HERTZ", "Hertz with delta^(1/4) damping, restitution exact head-on")
)
FRICTION_LAWS.register(
    "spring", ContactLaw("SPRING", "tangential spring with history, capped at mu |F_n|")
)
FRICTION_LAWS.register(
    "sliding", ContactLaw("SLIDING", "Coulomb sliding friction, regularised at small slip")
)
