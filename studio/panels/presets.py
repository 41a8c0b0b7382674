"""Presets panel: save the whole parameter set to TOML, load it back, reset to paper defaults."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import viser

from studio.presets import PresetError, load_preset, save_preset, to_toml
from studio.settings import StudioSettings, paper_defaults

DEFAULT_PRESET_PATH = "presets/studio.toml"


class PresetsPanel:
    """Buttons that read and write the studio's :class:`~studio.settings.StudioSettings`.

    Args:
        gui: The viser GUI API.
        get_settings: Returns the current parameter set.
        apply_settings: Shows a parameter set in every panel and replans.
        path: Initial preset file path (relative to the working directory).
    """

    def __init__(
        self,
        gui: viser.GuiApi,
        get_settings: Callable[[], StudioSettings],
        apply_settings: Callable[[StudioSettings], None],
        path: str = DEFAULT_PRESET_PATH,
    ):
        self._get, self._apply = get_settings, apply_settings
        with gui.add_folder("Presets"):
            self._path = gui.add_text("file (TOML)", initial_value=path)
            buttons = gui.add_button_group("preset", options=("Save", "Load", "Download"))
            self._reset = gui.add_button("Reset to paper defaults", icon=viser.Icon.RESTORE)
            self._message = gui.add_markdown("")
        buttons.on_click(self._on_button)
        self._reset.on_click(lambda _e: self.reset())

    @property
    def message(self) -> str:
        """The last message shown (saved, loaded, or why loading failed)."""
        return self._message.content

    def _on_button(self, event: viser.GuiEvent) -> None:
        choice = event.target.value
        if choice == "Save":
            self.save()
        elif choice == "Load":
            self.load()
        elif choice == "Download" and event.client is not None:
            event.client.send_file_download("studio.toml", to_toml(self._get()).encode())

    def save(self, path: str | None = None) -> Path | None:
        """Save the current parameters to ``path`` (the path field when None)."""
        target = path or self._path.value
        try:
            written = save_preset(self._get(), target)
        except OSError as err:
            self._message.content = f"**⚠ could not save** `{target}`: {err}"
            return None
        self._message.content = f"saved `{written}`"
        return written

    def load(self, path: str | None = None) -> StudioSettings | None:
        """Load and apply a preset; a bad file leaves the parameters unchanged and says why."""
        target = path or self._path.value
        try:
            settings = load_preset(target)
        except PresetError as err:
            self._message.content = f"**⚠ preset not loaded:** {err}"
            return None
        self._apply(settings)
        self._message.content = f"loaded `{target}`"
        return settings

    def reset(self) -> None:
        """Apply the paper's defaults to every panel."""
        self._apply(paper_defaults())
        self._message.content = "reset to the paper's defaults"
