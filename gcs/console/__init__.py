"""The operator console (Textual): ``swarmgcs console``. See docs/console.md.

It sees only ``LoopSnapshot``s and sends tuning and group verbs through a ``LoopPort``
(``port.GcsPort`` runs the loop on a thread of its own)."""

from .app import ConsoleApp, make_console
from gcs.loop.quit import QuitPolicy

from .port import GcsPort
from .port_api import LoopPort
from .screens.main import ConsoleSettings

__all__ = ["ConsoleApp", "ConsoleSettings", "GcsPort", "LoopPort", "QuitPolicy", "make_console"]
