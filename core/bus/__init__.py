"""The bus: eclipse-zenoh sessions and the messages that travel over them.

* :mod:`groundling.bus.keys` — key expressions under ``groundling/<robot>/``;
* :mod:`groundling.bus.codec` — versioned binary framing of dataclass messages,
  with arrays as raw buffers (never pickle, never arrays through JSON);
* :mod:`groundling.bus.messages` — the message types the core defines;
* :mod:`groundling.bus.session` — :class:`Bus`, the session wrapper every part reuses.
"""

from groundling.bus.codec import MessageError, decode, encode, message
from groundling.bus.session import Bus

__all__ = ["Bus", "MessageError", "decode", "encode", "message"]
