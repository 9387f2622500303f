"""Checks of solved motions, independent of the transcription."""
