"""Large letters for the flight mode: a 3 × 5 pixel font drawn with half-block characters.

Each glyph is 3 pixels wide and 5 tall; two pixel rows share one character cell (▀ ▄ █), so
a word is 3 terminal rows high and 4 columns per letter (one column of spacing).
"""

from __future__ import annotations

_FONT: dict[str, tuple[str, str, str, str, str]] = {
    "A": (".#.", "#.#", "###", "#.#", "#.#"),
    "B": ("##.", "#.#", "##.", "#.#", "##."),
    "C": (".##", "#..", "#..", "#..", ".##"),
    "D": ("##.", "#.#", "#.#", "#.#", "##."),
    "E": ("###", "#..", "##.", "#..", "###"),
    "F": ("###", "#..", "##.", "#..", "#.."),
    "G": (".##", "#..", "#.#", "#.#", ".##"),
    "H": ("#.#", "#.#", "###", "#.#", "#.#"),
    "I": ("###", ".#.", ".#.", ".#.", "###"),
    "J": ("..#", "..#", "..#", "#.#", ".#."),
    "K": ("#.#", "#.#", "##.", "#.#", "#.#"),
    "L": ("#..", "#..", "#..", "#..", "###"),
    "M": ("#.#", "###", "###", "#.#", "#.#"),
    "N": ("##.", "#.#", "#.#", "#.#", "#.#"),
    "O": (".#.", "#.#", "#.#", "#.#", ".#."),
    "P": ("##.", "#.#", "##.", "#..", "#.."),
    "Q": (".#.", "#.#", "#.#", "##.", ".##"),
    "R": ("##.", "#.#", "##.", "#.#", "#.#"),
    "S": (".##", "#..", ".#.", "..#", "##."),
    "T": ("###", ".#.", ".#.", ".#.", ".#."),
    "U": ("#.#", "#.#", "#.#", "#.#", "###"),
    "V": ("#.#", "#.#", "#.#", "#.#", ".#."),
    "W": ("#.#", "#.#", "###", "###", "#.#"),
    "X": ("#.#", "#.#", ".#.", "#.#", "#.#"),
    "Y": ("#.#", "#.#", ".#.", ".#.", ".#."),
    "Z": ("###", "..#", ".#.", "#..", "###"),
    "0": ("###", "#.#", "#.#", "#.#", "###"),
    "1": (".#.", "##.", ".#.", ".#.", "###"),
    "2": ("##.", "..#", ".#.", "#..", "###"),
    "3": ("##.", "..#", ".#.", "..#", "##."),
    "4": ("#.#", "#.#", "###", "..#", "..#"),
    "5": ("###", "#..", "##.", "..#", "##."),
    "6": (".##", "#..", "###", "#.#", "###"),
    "7": ("###", "..#", ".#.", ".#.", ".#."),
    "8": ("###", "#.#", "###", "#.#", "###"),
    "9": ("###", "#.#", "###", "..#", "##."),
    "-": ("...", "...", "###", "...", "..."),
    "_": ("...", "...", "...", "...", "###"),
    ".": ("...", "...", "...", "...", ".#."),
    " ": ("...", "...", "...", "...", "..."),
}
_HALF = {(False, False): " ", (True, False): "▀", (False, True): "▄", (True, True): "█"}
ROWS = 3


def big_text_width(text: str) -> int:
    """Columns ``big_text(text)`` needs."""
    return max(0, 4 * len(text) - 1)


def big_text(text: str, max_width: int | None = None) -> list[str] | None:
    """``text`` (upper-cased) as 3 rows of half blocks, or None if a character has no glyph or it
    would be wider than ``max_width`` columns."""
    text = text.upper()
    if not text or any(ch not in _FONT for ch in text):
        return None
    if max_width is not None and big_text_width(text) > max_width:
        return None
    pixel_rows = ["" for _ in range(6)]            # 5 glyph rows + 1 blank to fill 3 cells
    for i, ch in enumerate(text):
        glyph = _FONT[ch] + ("...",)
        for r in range(6):
            pixel_rows[r] += glyph[r] + ("." if i < len(text) - 1 else "")
    lines = []
    for cell_row in range(ROWS):
        top, bottom = pixel_rows[2 * cell_row], pixel_rows[2 * cell_row + 1]
        lines.append("".join(_HALF[(a == "#", b == "#")] for a, b in zip(top, bottom)))
    return lines
