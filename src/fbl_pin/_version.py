"""The installed version of fbl_pin (``fbl_pin.__version__``)."""

from importlib.metadata import PackageNotFoundError, version

try:
    #: The version of the installed distribution, from its metadata (``"0.1.0"``).
    __version__ = version("fbl_pin")
except PackageNotFoundError:  # running from a source tree that was not installed
    __version__ = "0.0.0"
