"""Errors that reach the user as a message.

Anything raised as :class:`JcorError` (or a subclass) is printed by the CLI as one clear line,
without a traceback. Library code raises it, or :class:`ValueError`, for bad input; it never
prints.
"""


class JcorError(Exception):
    """Bad input or a failed run, with a message that says what to do."""


class InputFileError(JcorError, ValueError):
    """A file that cannot be read as what it claims to be; the message names the file."""


class MissingInputError(InputFileError, FileNotFoundError):
    """An input file or folder that does not exist; the message names it."""
