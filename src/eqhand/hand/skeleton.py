"""The 21-joint hand skeleton: joint order, names, parents and finger chains.

The order is the one of Ge et al. 2019 (and of most RGB hand datasets): the wrist, then five
fingers from the thumb to the little finger, four joints each, from the base to the tip::

    0  wrist
    1  thumb CMC   2  thumb MCP   3  thumb IP    4  thumb tip
    5  index MCP   6  index PIP   7  index DIP   8  index tip
    9  middle MCP 10  middle PIP 11  middle DIP 12  middle tip
    13 ring MCP   14  ring PIP   15  ring DIP   16  ring tip
    17 little MCP 18  little PIP 19  little DIP 20  little tip

Ge et al. call the thumb's first joint "thumb MCP"; anatomically it is the carpometacarpal (CMC)
joint, so joint 1 here is the same point under its anatomical name. A finger's joints ``4 f + 1``
to ``4 f + 4`` (``f = 0`` thumb ... ``4`` little) form a chain whose parent is the wrist.

>>> JOINT_NAMES[1], JOINT_NAMES[12]
('thumb_cmc', 'middle_tip')
>>> PARENTS[5], PARENTS[6]
(0, 5)
"""

from __future__ import annotations

from ..errors import UsageError

FINGERS: tuple[str, ...] = ("thumb", "index", "middle", "ring", "little")
"""Finger names, in joint order (thumb first)."""

_THUMB_JOINTS = ("cmc", "mcp", "ip", "tip")
_FINGER_JOINTS = ("mcp", "pip", "dip", "tip")

JOINT_NAMES: tuple[str, ...] = ("wrist",) + tuple(
    f"{finger}_{joint}"
    for finger in FINGERS
    for joint in (_THUMB_JOINTS if finger == "thumb" else _FINGER_JOINTS)
)
"""The 21 joint names in the documented order."""

N_JOINTS: int = len(JOINT_NAMES)

PARENTS: tuple[int, ...] = (-1,) + tuple(
    0 if j % 4 == 0 else 4 * f + j for f in range(5) for j in range(4)
)
"""Parent joint of each joint (-1 for the wrist, the root)."""

TIPS: tuple[int, ...] = tuple(4 * f + 4 for f in range(5))
"""The five fingertip joints (leaves of the tree; they carry no skinning weight)."""


def finger_chain(finger: str | int) -> tuple[int, int, int, int]:
    """The four joint indices of one finger, base to tip.

    >>> finger_chain("index")
    (5, 6, 7, 8)
    """
    if isinstance(finger, str):
        if finger not in FINGERS:
            raise UsageError(f"unknown finger {finger!r}: expected one of {FINGERS}")
        f = FINGERS.index(finger)
    else:
        f = int(finger)
        if not 0 <= f < 5:
            raise UsageError(f"finger index must be in 0..4 (thumb..little), got {finger}")
    base = 4 * f + 1
    return (base, base + 1, base + 2, base + 3)


BONES: tuple[tuple[int, int], ...] = tuple((PARENTS[j], j) for j in range(1, N_JOINTS))
"""The 20 (parent, child) pairs, for drawing the skeleton."""


def joint_index(name: str) -> int:
    """Index of a joint by name (e.g. ``"ring_dip"``)."""
    try:
        return JOINT_NAMES.index(name)
    except ValueError:
        raise UsageError(
            f"unknown joint {name!r}: expected one of {', '.join(JOINT_NAMES)}"
        ) from None
