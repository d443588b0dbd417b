from .dialogs import ConfirmAction, KillConfirm, ValuePrompt
from .help import HelpScreen
from .main import ConsoleScreen

__all__ = ["ConfirmAction", "ConsoleScreen", "HelpScreen", "KillConfirm", "ValuePrompt"]
