"""Keeps the learnt pose models across a rebuilt fusion and, with a state file, across restarts.

The pipeline builds a board's Fusion (and so a fresh PoseModelBank) at its hello, and again when a
reconnected board's parameters differ. `adopt` is called with each new bank: it takes the state of
the bank it replaces when both have the same fingerprint (capskin.model.state_file), else the
board's entry in the state file read at the first adopt; anything unusable is one log line and the
bank stays fresh (it learns, and says "learning", as at a first start). `save` writes every board's
bank (boards not connected this run keep their saved entry), `maybe_save` does so at the interval.
Without a state file only the in-memory carry-over happens (replay does the same, so it matches).
"""

from __future__ import annotations

import logging
import math
import os
from collections.abc import Callable, Sequence
from pathlib import Path

from capskin.model.bank import PoseModelBank
from capskin.model.state_file import (
    BoardState,
    StateFileError,
    differences,
    fingerprint,
    read_state_file,
    write_state_file,
)

log = logging.getLogger(__name__)
MODEL_STATE_METADATA = "model_state:"  # + board: a recording's note that its pose model was restored


class ModelStore:
    """The boards' banks by name; `state_file` "" keeps them in memory only."""

    def __init__(
        self,
        state_file: str | Path = "",
        save_interval_s: float = 0.0,
        on_restore: Callable[[str, dict[str, str]], None] | None = None,
    ) -> None:
        self.path = Path(state_file) if state_file else None
        self.on_restore = on_restore  # (board, note): e.g. the recording's metadata says so
        self.save_interval_s = save_interval_s
        self.banks: dict[
            str, tuple[PoseModelBank, list[str], list[str]]
        ] = {}  # board -> bank, sensors, joints
        self._saved: dict[str, BoardState] | None = None  # the file's entries (None: not read yet)
        self._unusable = False  # the file exists but cannot be read: kept aside at the first save
        self._last_save_s = -math.inf
        self.restored: dict[str, str] = {}  # board -> where its bank came from ("file", "carried over")
        self.n_saves = 0

    def adopt(
        self,
        board: str,
        bank: PoseModelBank,
        sensor_names: Sequence[str],
        joint_names: Sequence[str],
        previous: PoseModelBank | None = None,
    ) -> str:
        """Give a freshly built bank the state it should start from; returns "carried over", "file"
        or "fresh". Never raises for a bad file or a mismatch: logs one line and keeps it fresh."""
        sensors, joints = list(sensor_names), list(joint_names)
        self.banks[board] = (bank, sensors, joints)
        now = fingerprint(bank, sensors, joints)
        if previous is not None:
            diff = differences(fingerprint(previous, sensors, joints), now)
            if not diff:
                bank.load_state(previous.state())
                return self._note(board, "carried over")
            log.warning("%s: pose model restarts (the new parameters change %s)", board, ", ".join(diff))
            return self._note(board, "fresh")
        entry = self._file_entries().get(board)
        if entry is None:
            return self._note(board, "fresh")
        diff = differences(entry.fingerprint, now)
        if diff:
            log.warning(
                "%s: model state in %s is for another model (%s differ): fresh pose model",
                board,
                self.path,
                ", ".join(diff),
            )
            return self._note(board, "fresh")
        fresh = bank.state()
        try:
            bank.load_state(entry.state)
        except Exception as exc:  # noqa: BLE001 - whatever the file holds, the bank starts fresh then
            bank.load_state(fresh)  # a check after assigning (e.g. the local-cell table) may have failed
            log.warning("%s: model state in %s does not fit (%s): fresh pose model", board, self.path, exc)
            return self._note(board, "fresh")
        log.info("%s: pose model restored from %s (%d frames learnt before)", board, self.path, bank.i)
        if self.on_restore is not None:
            self.on_restore(board, {"restored_from": str(self.path), "frames_learnt": str(bank.i)})
        return self._note(board, "file")

    def _note(self, board: str, origin: str) -> str:
        self.restored[board] = origin
        return origin

    def _file_entries(self) -> dict[str, BoardState]:
        if self._saved is None:
            self._saved = {}
            if self.path is not None and self.path.exists():
                try:
                    self._saved = read_state_file(self.path)
                except StateFileError as exc:
                    log.warning("model state not restored: %s; fresh pose models", exc)
                    self._unusable = True
        return self._saved

    def maybe_save(self, now_s: float) -> bool:
        """Save if `save_interval_s` (> 0) has passed since the last save; True if it saved."""
        if self.save_interval_s <= 0 or now_s - self._last_save_s < self.save_interval_s:
            return False
        if math.isinf(self._last_save_s):  # the interval counts from the first call
            self._last_save_s = now_s
            return False
        self._last_save_s = now_s
        return self.save()

    def save(self) -> bool:
        """Write every bank (and the file's entries for boards not seen this run); True if written.
        A failure (disk full, no permission) is one log line: the daemon goes on."""
        if self.path is None or not self.banks:
            return False
        boards = dict(self._file_entries())
        try:
            for board, (bank, sensors, joints) in self.banks.items():
                boards[board] = BoardState(fingerprint(bank, sensors, joints), bank.state())
            if self._unusable:  # keep the unreadable file for inspection rather than overwrite it
                os.replace(self.path, self.path.with_name(self.path.name + ".unusable"))
                self._unusable = False
            write_state_file(self.path, boards)
        except Exception as exc:  # noqa: BLE001 - a failed save never ends the run
            log.error("model state not saved to %s: %s", self.path, exc)
            return False
        self.n_saves += 1
        return True
