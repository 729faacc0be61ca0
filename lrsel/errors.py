"""The error raised for bad user input (unknown names, malformed specs, bad values)."""


class UserError(ValueError):
    """A mistake in what the user asked for. The CLI prints it as one line and exits with 2."""


def unknown(kind: str, name: str, accepted) -> UserError:
    """``UserError`` for an unknown ``kind`` called ``name``, listing the accepted names."""
    return UserError(f"unknown {kind} {name!r}; accepted: {', '.join(sorted(accepted))}")
