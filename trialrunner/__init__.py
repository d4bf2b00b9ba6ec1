"""trialrunner: run, record and summarize human-subject trials with an assistive robot."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("trialrunner")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"

__all__ = ["__version__"]
