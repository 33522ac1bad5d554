"""Text to speech with the timing of every word: the engine interface and espeak-ng behind it.

speech_node needs, for each utterance, the samples and when each word starts in them (to report
the word sounding now, and to measure how well motion lines up with sound). Any engine that can
say that fits `TextToSpeech`; espeak-ng ships with the package's system dependencies and runs
anywhere.

espeak-ng is called through its C API (libespeak-ng.so.1, ctypes) because that is where the word
events with their audio positions are: the `espeak-ng` command writes a WAV but no timing, and
no maintained Python binding exposes the events (pyttsx3's onWord gives text positions only).
"""

from __future__ import annotations

import ctypes
import ctypes.util
import threading
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np


class SpeechError(RuntimeError):
    """The engine cannot synthesise: missing library or voice, or a failed call."""


@dataclass(frozen=True)
class Word:
    text: str
    start: float     # s from the utterance's first sample
    end: float


@dataclass(frozen=True)
class Speech:
    samples: np.ndarray          # mono float32 in [-1, 1]
    sample_rate: int
    words: tuple[Word, ...] = field(default_factory=tuple)

    @property
    def duration(self) -> float:
        return len(self.samples) / self.sample_rate

    def word_at(self, t: float) -> str:
        """The word sounding `t` s into the utterance ('' between words)."""
        for word in self.words:
            if word.start <= t < word.end:
                return word.text
        return ''


class TextToSpeech(Protocol):
    def synthesize(self, text: str) -> Speech: ...


# espeak-ng's speak_lib.h
AUDIO_OUTPUT_SYNCHRONOUS = 2
INITIALIZE_DONT_EXIT = 0x8000
POS_CHARACTER = 1
CHARS_UTF8 = 1
EVENT_LIST_TERMINATED, EVENT_WORD, EVENT_END, EVENT_MSG_TERMINATED = 0, 1, 5, 6
PARAMETER_RATE = 1
EE_OK = 0


class _Event(ctypes.Structure):
    _fields_ = [('type', ctypes.c_int), ('unique_identifier', ctypes.c_uint),
                ('text_position', ctypes.c_int), ('length', ctypes.c_int),
                ('audio_position', ctypes.c_int), ('sample', ctypes.c_int),
                ('user_data', ctypes.c_void_p), ('id', ctypes.c_char * 8)]


_CALLBACK = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.POINTER(ctypes.c_short), ctypes.c_int,
                             ctypes.POINTER(_Event))
# espeak-ng keeps one global state per process: every EspeakNG shares the library and this lock
_LOCK = threading.Lock()
_LIBRARY: list = []


def _library():
    if not _LIBRARY:
        name = ctypes.util.find_library('espeak-ng') or 'libespeak-ng.so.1'
        try:
            lib = ctypes.CDLL(name)
        except OSError as err:
            raise SpeechError(f'espeak-ng is not installed ({err}): sudo apt install espeak-ng '
                              f'(make setup installs it)') from err
        lib.espeak_Initialize.restype = ctypes.c_int
        lib.espeak_Initialize.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.c_char_p, ctypes.c_int]
        lib.espeak_SetSynthCallback.argtypes = [_CALLBACK]
        lib.espeak_SetVoiceByName.argtypes = [ctypes.c_char_p]
        lib.espeak_SetParameter.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.c_int]
        lib.espeak_Synth.argtypes = [ctypes.c_void_p, ctypes.c_size_t, ctypes.c_uint, ctypes.c_int,
                                     ctypes.c_uint, ctypes.c_uint, ctypes.c_void_p, ctypes.c_void_p]
        rate = lib.espeak_Initialize(AUDIO_OUTPUT_SYNCHRONOUS, 0, None, INITIALIZE_DONT_EXIT)
        if rate <= 0:
            raise SpeechError('espeak-ng could not initialise (is espeak-ng-data installed?)')
        _LIBRARY.append((lib, rate))
    return _LIBRARY[0]


class EspeakNG:
    """espeak-ng with a voice (e.g. en-us) and a speaking rate in words per minute."""

    def __init__(self, voice: str = 'en-us', words_per_minute: int = 150) -> None:
        if not 80 <= words_per_minute <= 450:
            raise SpeechError(f'words_per_minute must be in 80..450 (espeak-ng), got {words_per_minute}')
        self.voice, self.words_per_minute = voice, int(words_per_minute)
        self.lib, self.sample_rate = _library()
        with _LOCK:
            self._select_voice()

    def _select_voice(self) -> None:
        if self.lib.espeak_SetVoiceByName(self.voice.encode()) != EE_OK:
            raise SpeechError(f'espeak-ng has no voice {self.voice!r}: list them with '
                              f'`espeak-ng --voices` (e.g. en-us, en-gb, fr, de, ja)')
        self.lib.espeak_SetParameter(PARAMETER_RATE, self.words_per_minute, 0)

    def synthesize(self, text: str) -> Speech:
        if not text.strip():
            raise SpeechError('nothing to say: the text is empty')
        pieces: list[np.ndarray] = []
        starts: list[tuple[int, int, float]] = []      # text position, length, s

        def callback(wav, count, events):
            if count > 0:
                pieces.append(np.ctypeslib.as_array(wav, shape=(count,)).copy())
            i = 0
            while events[i].type != EVENT_LIST_TERMINATED:
                event = events[i]
                if event.type == EVENT_WORD:
                    starts.append((event.text_position, event.length, event.audio_position / 1e3))
                i += 1
            return 0

        encoded = text.encode('utf-8')
        with _LOCK:
            c_callback = _CALLBACK(callback)       # kept alive until espeak_Synth returns
            self.lib.espeak_SetSynthCallback(c_callback)
            self._select_voice()                   # another EspeakNG may have changed them
            status = self.lib.espeak_Synth(encoded, len(encoded) + 1, 0, POS_CHARACTER, 0,
                                           CHARS_UTF8, None, None)
        if status != EE_OK:
            raise SpeechError(f'espeak-ng failed to synthesise (error {status})')
        samples = (np.concatenate(pieces) if pieces else np.zeros(0, np.int16)).astype(np.float32) / 32768
        if not len(samples):
            raise SpeechError(f'espeak-ng produced no audio for {text!r}')
        duration = len(samples) / self.sample_rate
        words = []
        for i, (position, length, start) in enumerate(starts):
            end = starts[i + 1][2] if i + 1 < len(starts) else duration
            # positions count characters from 1 (espeak-ng's convention for UTF-8 input)
            words.append(Word(text[position - 1:position - 1 + length], start, max(start, end)))
        return Speech(samples, self.sample_rate, tuple(words))
