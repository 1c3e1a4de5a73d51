"""Every chip's ids from hello: logged at connect, a chip not answering warned about, in the metadata."""

from __future__ import annotations

import dataclasses
import logging

from capskin.config import default_config
from capskin.link.session import _log_chips
from capskin.pipeline.live import hello_metadata
from support.fake_board import FakeBoard


def test_chip_ids_logged_and_a_silent_chip_warned(caplog):
    fb = FakeBoard(c_pf=lambda t: (20.0,) * 8, n_channels=8)
    fb.close()
    hello = dataclasses.replace(fb.hello(), chip_mfrs=(0x5449, 0), chip_devs=(0x3055, 0))
    cfg = dataclasses.replace(default_config().boards[0], chips=2)
    with caplog.at_level(logging.INFO, logger="capskin.link.session"):
        _log_chips(cfg, hello)
    text = caplog.text
    assert "2 chip(s): 0x5449/0x3055 0x0000/0x0000" in text
    assert "chip 1 not answering" in text and "chip 0 not answering" not in text
    assert "config chips" not in text  # the count agrees
    assert hello_metadata(hello)["chips"] == "0x5449/0x3055 0x0000/0x0000"
    caplog.clear()
    with caplog.at_level(logging.INFO, logger="capskin.link.session"):
        _log_chips(default_config().boards[0], fb.hello())
    assert "the board reports 2 chip(s), config chips = 1" in caplog.text
    old = dataclasses.replace(fb.hello(), chip_mfrs=None, chip_devs=None)  # an older firmware: the first only
    assert hello_metadata(old)["chips"] == "0x5449/0x3055"
