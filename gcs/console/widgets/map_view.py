"""The plan view: a ``map_render`` drawing sized to the widget."""

from __future__ import annotations

from rich.text import Text
from textual.widgets import Static

from ..map_render import MapLayers, MapView, render_map


class MapPanel(Static):
    DEFAULT_CSS = """
    MapPanel { height: 1fr; min-height: 8; }
    """

    def __init__(self, **kwargs: object) -> None:
        super().__init__(**kwargs)  # type: ignore[arg-type]
        self.view = MapView()
        self._layers: MapLayers | None = None

    def on_mount(self) -> None:
        self._title()

    def _title(self) -> None:
        cell_m = 2 * self.view.m_per_dot
        zoom = "auto" if self.view.auto else "> < zoom"
        self.border_title = (f"map  N↑ E→  1 col = {cell_m:g} m ({zoom})  {'follow' if self.view.follow else 'fixed'}  "
                             "[red]wall[/] [yellow]fence[/] [cyan]L[/] [magenta]R[/] plane, tick = normal  "
                             "[bold yellow]→[/] push α·ū")

    def show(self, layers: MapLayers) -> None:
        self._layers = layers
        self.refresh()

    def zoom(self, delta: int) -> None:
        self.view.zoom(delta)
        self._title()
        self.refresh()

    def toggle_follow(self) -> None:
        self.view.follow = not self.view.follow
        self._title()

    def render(self) -> Text:
        if self._layers is None:
            return Text("no positions yet", style="dim")
        size = self.content_size
        zoom = self.view.zoom_index
        text = render_map(size.width, size.height, self._layers, self.view)
        if self.view.zoom_index != zoom:  # the automatic zoom moved: the scale in the title too
            self._title()
        return text
