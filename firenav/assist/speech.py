"""Spoken cues as WAV files through espeak-ng (the Debian package `espeak-ng`; `.ci/run` installs it).

No network and no model downloads: espeak-ng is a formant synthesiser that ships its voices. When it is not
installed, `SpeechUnavailable` says so and how to install it.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

from firenav.io import atomic_path


class SpeechUnavailable(RuntimeError):
    """espeak-ng is not installed (or failed)."""


def espeak_path() -> str | None:
    """The espeak-ng executable, or None."""
    return shutil.which("espeak-ng")


def speak_to_wav(text: str, path: str | os.PathLike[str], voice: str = "en", words_per_minute: int = 160) -> Path:
    """Synthesise `text` into the WAV file `path` (written atomically); returns the path.

    Raises SpeechUnavailable when espeak-ng is missing or fails, ValueError for empty text.
    """
    if not text.strip():
        raise ValueError("speak_to_wav: nothing to say (empty text)")
    exe = espeak_path()
    if exe is None:
        raise SpeechUnavailable(
            "espeak-ng is not installed: `apt-get install espeak-ng` (Debian/Ubuntu) to get spoken cues as WAV files"
        )
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(out) as tmp:  # espeak-ng writes the temporary file; a failure leaves `out` as it was
        try:
            res = subprocess.run(
                [exe, "-v", voice, "-s", str(int(words_per_minute)), "-w", str(tmp), "--", text],
                capture_output=True,
                text=True,
                timeout=30,
            )
        except (OSError, subprocess.TimeoutExpired) as exc:
            raise SpeechUnavailable(f"espeak-ng failed: {exc}") from None
        if res.returncode != 0 or not tmp.exists() or tmp.stat().st_size == 0:
            raise SpeechUnavailable(f"espeak-ng failed (exit {res.returncode}): {res.stderr.strip()[:200]}")
    return out
