"""The errors lrsel explains in one line: bad user input, and a repetition that failed."""


class UserError(ValueError):
    """A mistake in what the user asked for. The CLI prints it as one line and exits with 2."""


def unknown(kind: str, name: str, accepted) -> UserError:
    """``UserError`` for an unknown ``kind`` called ``name``, listing the accepted names."""
    return UserError(f"unknown {kind} {name!r}; accepted: {', '.join(sorted(accepted))}")


class RepetitionFailed(RuntimeError):
    """A repetition stopped: the physics became unstable or the agent produced a non-finite
    value. The message is one line naming repetition, trial, step and the likely cause."""
