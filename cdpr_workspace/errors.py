"""The one base of the errors a user's input causes.

Every error the package raises for input it cannot compute (a robot file, a
request, a parameter, a path or atlas file, a command-line option) is an
:class:`InputError`, whose message names the field, the value and the reason,
with SI units.  The command line exits with code 2 on one, a service refuses
the request with its message; anything else is a defect of the package.
:class:`OperationError` is what cannot be carried out for a reason outside the
input (no node answers, a bag cannot be written): also code 2, also its message.
"""


class InputError(ValueError):
    """Input that cannot be computed; the message names the field and the reason."""


class OperationError(RuntimeError):
    """A valid request that cannot be carried out here (the message says why)."""


__all__ = ["InputError", "OperationError"]
