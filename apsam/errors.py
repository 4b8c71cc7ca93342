"""Errors the user can act on.

Every problem with what the user gave (a file, a parameter, a command-line value) is raised as
:class:`InputError` with a one-line message that says what is wrong and where. The command line
prints that line to stderr and exits with status 2; it never shows a traceback for these.
"""


class InputError(ValueError):
    """Bad user input: unreadable file, wrong column, non-physical value, ...

    The message is a single line naming the file, row, column or parameter concerned.
    """

    def __init__(self, message: str):
        super().__init__(" ".join(str(message).split()))
