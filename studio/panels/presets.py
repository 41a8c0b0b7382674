"""Presets panel: save the parameter set to TOML in the data folder, load it back, reset."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import viser

from studio.datafiles import DataFolder
from studio.presets import SUFFIX, PresetError, load_named, save_named, to_toml
from studio.settings import StudioSettings, paper_defaults, robot_defaults

DEFAULT_PRESET_NAME = "studio"
NONE_LISTED = "(no presets saved yet)"
RESETS = ("robot defaults", "paper's Table I")


def literal(text: str) -> str:
    """Text as a markdown code span: shown as it is (names and errors are not markup)."""
    return "`" + text.replace("`", "'").replace("\n", " ").replace("\r", " ") + "`"


class PresetsPanel:
    """Buttons that read and write the studio's :class:`~studio.settings.StudioSettings`.

    Presets live in the data folder; the name field takes a file name (``.toml``
    is added), never a path, and the dropdown lists the presets that are there.

    Args:
        gui: The viser GUI API.
        get_settings: Returns the current parameter set.
        apply_settings: Shows a parameter set in every panel and replans.
        folder: The data folder.
        name: Initial preset name.
    """

    def __init__(
        self,
        gui: viser.GuiApi,
        get_settings: Callable[[], StudioSettings],
        apply_settings: Callable[[StudioSettings], None],
        folder: DataFolder,
        name: str = DEFAULT_PRESET_NAME,
    ):
        self._get, self._apply = get_settings, apply_settings
        self.folder = folder
        with gui.add_folder("Presets"):
            self._name = gui.add_text(
                "name", initial_value=name, hint=f"A file name in the data folder ({SUFFIX} added)."
            )
            self._files = gui.add_dropdown(
                "saved presets", options=(NONE_LISTED,), hint="Pick one to fill in the name."
            )
            buttons = gui.add_button_group(
                "preset", options=("Save", "Load", "Download", "Refresh list")
            )
            self._reset = gui.add_button_group("reset to", options=RESETS)
            self._message = gui.add_markdown("")
        buttons.on_click(self._on_button)
        self._files.on_update(self._on_pick)
        self._reset.on_click(lambda e: self.reset(paper=e.target.value == RESETS[1]))
        self.refresh_list()

    @property
    def message(self) -> str:
        """The last message shown (saved, loaded, or why loading failed)."""
        return self._message.content

    @property
    def listed(self) -> tuple[str, ...]:
        """The presets the dropdown offers."""
        return tuple(o for o in self._files.options if o != NONE_LISTED)

    def refresh_list(self) -> None:
        """Re-read the data folder's presets into the dropdown."""
        try:
            names = self.folder.names(SUFFIX)
        except ValueError as err:
            self._message.content = f"**⚠ data folder:** {literal(str(err))}"
            names = []
        options = tuple(names) or (NONE_LISTED,)
        if tuple(self._files.options) != options:
            self._files.options = options

    def _on_pick(self, _event: object) -> None:
        picked = self._files.value
        if picked != NONE_LISTED:
            self._name.value = picked.removesuffix(SUFFIX)

    def _on_button(self, event: viser.GuiEvent) -> None:
        choice = event.target.value
        if choice == "Save":
            self.save()
        elif choice == "Load":
            self.load()
        elif choice == "Refresh list":
            self.refresh_list()
        elif choice == "Download" and event.client is not None:
            event.client.send_file_download("studio.toml", to_toml(self._get()).encode())

    def save(self, name: str | None = None) -> Path | None:
        """Save the current parameters as ``name`` (the name field when None)."""
        target = self._name.value if name is None else name
        try:
            written = save_named(self._get(), self.folder, target)
        except PresetError as err:
            self._message.content = f"**⚠ not saved:** {literal(str(err))}"
            return None
        self._message.content = f"saved {literal(written.name)} in the data folder"
        self.refresh_list()
        return written

    def load(self, name: str | None = None) -> StudioSettings | None:
        """Load and apply a preset; a bad file leaves the parameters unchanged and says why."""
        target = self._name.value if name is None else name
        try:
            settings = load_named(self.folder, target)
        except PresetError as err:
            self._message.content = f"**⚠ preset not loaded:** {literal(str(err))}"
            self.refresh_list()
            return None
        self._apply(settings)
        self._message.content = f"loaded {literal(target)}"
        self.refresh_list()
        return settings

    def reset(self, paper: bool = False) -> None:
        """Apply the robot's defaults (or the paper's approach MPC and jump NLP) to every panel.

        Args:
            paper: Table I's planner parameters (:func:`~studio.settings.paper_defaults`)
                instead of the robot's (:func:`~studio.settings.robot_defaults`).
        """
        self._apply(paper_defaults() if paper else robot_defaults())
        self._message.content = f"reset to the {'paper' if paper else 'robot'}'s defaults"
