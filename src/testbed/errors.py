"""Exception hierarchy: every user-facing problem is a TestbedError with a one-line message."""


class TestbedError(Exception):
    """Base class of the errors that CLIs report in one line with exit status 2."""

    __test__ = False  # not a pytest test class, despite the name


class ScenarioError(TestbedError):
    """A scenario file is malformed or inconsistent."""


class TerrainError(TestbedError):
    """A terrain source (array file, DEM) is missing, unreadable or invalid."""


class ControllerFileError(TestbedError):
    """A controller file is missing, unreadable or invalid."""
