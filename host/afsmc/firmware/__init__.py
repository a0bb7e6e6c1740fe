"""The fixed-point firmware core on the host: ctypes binding (lib), the one SI<->raw
conversion and input quantisation (convert), and the in-process FixedController."""

from afsmc.firmware.controller import ConfigureError, FixedController
from afsmc.firmware.convert import (ConversionError, RawInput, RawParams, quantise_input,
                                    to_raw_params)
from afsmc.firmware.lib import FirmwareLibError

__all__ = ["FixedController", "ConfigureError", "ConversionError", "FirmwareLibError",
           "RawInput", "RawParams", "quantise_input", "to_raw_params"]
