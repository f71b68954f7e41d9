"""The one error type that names a field: :class:`ModelError` (``field``, ``reason``).

Every room raises it for an input it cannot serve: the models, the refinement problem
(``ocp.problem.ProblemError``, its name there), the maneuver library
(``planning.maneuvers.library.LibraryError``) and the service (``DomainError``; a
solver process's error crossing back, ``DomainFailure``, is one too).  The service
answers it as a 422 problem document naming the field; a caller that knows where the
input sits in its own request re-roots the field with :meth:`ModelError.under`
(``metric`` -> ``vehicle.metric``).  The other names are aliases, kept because
removing them would touch many files; ``models.vehicle`` re-exports it, as the
library has always imported it from there.
"""

from __future__ import annotations


def rooted(root: str, field: str) -> str:
    """``field`` as a path under ``root``: ``rooted("vehicle", "metric")`` is
    ``vehicle.metric``; a field already under ``root`` (``vehicle.metric``,
    ``vehicle[0]``) or an empty ``root`` leaves it as it is, and an empty field (the
    input as a whole) becomes ``root``."""
    if not root:
        return field
    if not field:
        return root
    if field == root or field.startswith((f"{root}.", f"{root}[")):
        return field
    return f"{root}.{field}"


class ModelError(ValueError):
    """An input that cannot be served: ``field`` names it (a dotted path, ``""`` for
    the input as a whole), ``reason`` says why."""

    def __init__(self, field: str, reason: str) -> None:
        super().__init__(f"{field}: {reason}" if field else reason)
        self.field = field
        self.reason = reason

    def under(self, root: str) -> ModelError:
        """The same error with its field named under ``root`` (:func:`rooted`), to raise
        ``from`` this one."""
        return ModelError(rooted(root, self.field), self.reason)
