"""The operator's page: the cell as a live graph, served by the daemon on its HTTP port.

``page_routes`` gives ``ControlServer`` the page (``/``), its assets (shipped in the wheel:
no CDN, plant networks are offline), its data (``/api/cell``), its live stream
(``/api/stream``, Server-Sent Events) and the editor: wiring by pick (``/api/candidates``,
ranked with reasons; ``/api/preview``, ``/api/edit``) and the undo of its last write
(``/api/undo/preview``, ``/api/undo``); the layouts its pages computed (``/api/layouts``), so
that a new browser draws without laying the cell out again (kept in the state directory
across restarts, ``LayoutFile``). It sits above the controller and below
``wired.commands.run``, which lends it the daemon's state as callables (``CellSource``).
"""

from wired.web.auth import EditPolicy, EditSetupError, edit_policy, page_link
from wired.web.cell import CellSource
from wired.web.layout_file import FILE_NAME as LAYOUTS_FILE
from wired.web.layout_file import LayoutFile
from wired.web.layouts import LayoutStore
from wired.web.recent import LatestPlan, RecentEvents
from wired.web.routes import page_routes

__all__ = [
    "LAYOUTS_FILE",
    "CellSource",
    "EditPolicy",
    "EditSetupError",
    "LatestPlan",
    "LayoutFile",
    "LayoutStore",
    "RecentEvents",
    "edit_policy",
    "page_link",
    "page_routes",
]
