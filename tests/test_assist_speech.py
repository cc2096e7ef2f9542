"""Spoken cues through espeak-ng: a WAV file with content, or a clear message when espeak-ng is missing."""

from __future__ import annotations

import wave
from pathlib import Path

import pytest

from firenav.assist import speech


@pytest.mark.skipif(speech.espeak_path() is None, reason="espeak-ng is not installed (.ci/run installs it)")
def test_cue_becomes_a_wav_file(tmp_path: Path) -> None:
    p = speech.speak_to_wav("Turn left, then 6 metres to the door.", tmp_path / "cue.wav")
    assert p.exists() and p.stat().st_size > 1000
    with wave.open(str(p)) as w:
        assert w.getnframes() / w.getframerate() > 0.5  # seconds of speech
    assert not list(tmp_path.glob(".*tmp*"))  # written atomically


def test_missing_espeak_is_said_clearly(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setattr(speech.shutil, "which", lambda name: None)
    with pytest.raises(speech.SpeechUnavailable, match="espeak-ng is not installed"):
        speech.speak_to_wav("Stop.", tmp_path / "x.wav")
    with pytest.raises(ValueError, match="empty"):
        speech.speak_to_wav("  ", tmp_path / "x.wav")
