"""Errors a user can cause. The CLI prints them as one line and exits non-zero, no traceback."""


class UserError(Exception):
    """Bad input from the user: a scenario file, a --set override, an argument."""


class ScenarioError(UserError):
    """A scenario file that does not validate. The message names the file, the key, the problem."""

    def __init__(self, source: str, key: str, problem: str) -> None:
        self.source = source
        self.key = key
        self.problem = problem
        super().__init__(f"{source}: {key}: {problem}")
