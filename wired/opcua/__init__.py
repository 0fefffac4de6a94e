"""The client side of OPC UA: sessions and their settings, the discovery browser, errors.

cell = await discover(["opc.tcp://10.0.0.2:4840", "opc.tcp://10.0.0.3:4840"])
"""

from wired.opcua.discovery import Discoverer, discover
from wired.opcua.session import Session, open_session
from wired.opcua.settings import ConnectionSettings, DiscoveryOptions, SettingsError

__all__ = [
    "ConnectionSettings",
    "Discoverer",
    "DiscoveryOptions",
    "Session",
    "SettingsError",
    "discover",
    "open_session",
]
