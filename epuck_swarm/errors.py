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


def read_toml(path, what: str, field: str) -> dict:
    """Read a TOML file; a missing or malformed one is a one-line ConfigError.

    Args:
        path: the file.
        what: what the file is, for the message ("design file", "scenario file").
        field: the name the user gave it under (a positional argument's name).
    """
    import tomllib
    from pathlib import Path

    path = Path(path)
    if not path.is_file():
        raise ConfigError(field, str(path), f"an existing {what} (.toml)")
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
        msg = str(e).splitlines()[0] if str(e) else "invalid TOML"
        raise ConfigError(f"{what} {path}", msg, "valid TOML") from None
