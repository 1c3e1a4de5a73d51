"""Flash and configure a board: mpy-cross build, staged mpremote install, hello check."""

from capskin.flash.board import BoardInfo, FlashError
from capskin.flash.flow import FlashResult, flash

__all__ = ["BoardInfo", "FlashError", "FlashResult", "flash"]
