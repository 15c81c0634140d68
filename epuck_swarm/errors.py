"""The one error type that user input can raise, so the CLI can print it on one line."""


class ConfigError(ValueError):
    """A user-supplied value is invalid.

    Args:
        field: the name the user wrote (a flag such as ``--density`` or a file key).
        value: what was given.
        allowed: a human description of the allowed values.
    """

    def __init__(self, field: str, value: object, allowed: str):
        self.field = field
        self.value = value
        self.allowed = allowed
        super().__init__(f"{field}: {value!r} is not allowed; allowed: {allowed}")
