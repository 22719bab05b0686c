"""The status bar's overall progress bar and Cancel button for evaluations.

Why a delay before they appear: a slider drag makes a job every few milliseconds, and showing and
hiding widgets re-lays out the status bar, which repaints the whole window (the GL viewer included)
each time, about 20 ms per move on llvmpipe. A job that runs BUSY_SHOW_S shows them.
"""

from __future__ import annotations

from collections.abc import Callable

from PySide6.QtCore import QObject, QTimer
from PySide6.QtWidgets import QProgressBar, QPushButton, QStatusBar

BUSY_SHOW_S = 0.25


class BusyIndicator(QObject):
    """Owns the progress bar (0..1000: the whole job) and Cancel; `set_busy` follows the evaluator."""

    def __init__(self, bar: QStatusBar, cancel: Callable[[], None], still_busy: Callable[[], bool]) -> None:
        super().__init__(bar)
        self.progress_bar = QProgressBar()
        self.progress_bar.setRange(0, 1000)
        self.progress_bar.setMaximumWidth(220)
        self.progress_bar.setTextVisible(True)
        self.progress_bar.setFormat("%p%")
        self.cancel_button = QPushButton("Cancel")
        self.cancel_button.setToolTip("stop the evaluation (Esc in the node editor); finished nodes stay cached")
        self.cancel_button.clicked.connect(cancel)
        bar.addPermanentWidget(self.progress_bar)
        bar.addPermanentWidget(self.cancel_button)
        self._still_busy = still_busy
        self._timer = QTimer(self)
        self._timer.setSingleShot(True)
        self._timer.timeout.connect(self._show)
        self.set_busy(False)

    def set_busy(self, busy: bool) -> None:
        if busy:
            self.progress_bar.setValue(0)
            if not self.progress_bar.isVisible() and not self._timer.isActive():
                self._timer.start(round(BUSY_SHOW_S * 1000))
            return
        self._timer.stop()
        self.progress_bar.setVisible(False)
        self.cancel_button.setVisible(False)

    def set_fraction(self, fraction: float) -> None:
        """The whole job's fraction done (Evaluator.jobProgress)."""
        self.progress_bar.setValue(round(min(max(fraction, 0.0), 1.0) * 1000))

    def _show(self) -> None:
        if self._still_busy():
            self.progress_bar.setVisible(True)
            self.cancel_button.setVisible(True)
