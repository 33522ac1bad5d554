"""Utterances for the synthetic corpus: built-in sentence generators and espeak-ng rendering.

An utterance is 1-4 phrases separated by pauses (SSML breaks), spoken by one of several voices
with its own pitch, speed and amplitude, in English or Japanese.
"""

from __future__ import annotations

import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path
from xml.sax.saxutils import escape

import numpy as np

_EN_SUBJECTS = ['I', 'we', 'my friend', 'the robot', 'everyone', 'our team', 'the teacher',
                'nobody', 'my sister', 'the children', 'this city', 'the weather']
_EN_VERBS = ['really liked', 'never understood', 'wanted to see', 'talked about', 'remembered',
             'could build', 'should try', 'will explain', 'had forgotten', 'always enjoyed']
_EN_OBJECTS = ['the big red house', 'a small garden', 'the new project', 'these old books',
               'the mountains in winter', 'a long journey', 'that funny story', 'the music',
               'our last meeting', 'a cup of coffee', 'the answer', 'this strange idea']
_EN_TAILS = ['', ' today', ' every morning', ' last year', ' at the station', ' very much',
             ' again and again', ' right now', ' with great care']
_EN_OPENERS = ['Well,', 'You know,', 'Honestly,', 'So,', 'Actually,', 'Look,', '']

_JA_OPENERS = ['ええと、', 'そうですね、', 'じつは、', 'たぶん、', '']
_JA_TOPICS = ['わたしは', 'ともだちは', 'このロボットは', 'せんせいは', 'みんなは', 'あには']
_JA_OBJECTS = ['あたらしいほんを', 'おおきなやまを', 'ふるいしゃしんを', 'あかいくるまを',
               'おいしいりょうりを', 'きれいなはなを', 'むずかしいもんだいを']
_JA_VERBS = ['よみました', 'みたいです', 'さがしています', 'わすれました', 'つくりました',
             'たのしみにしています', 'かいました']
_JA_TAILS = ['', 'きのう', 'まいにち', 'ゆっくり', 'いっしょに']

# espeak-ng voices: (language, voice name)
VOICES = [('en', 'en-us'), ('en', 'en-gb'), ('en', 'en-us+f3'), ('en', 'en-gb-x-rp+m3'),
          ('en', 'en-us+m5'), ('ja', 'ja'), ('ja', 'ja+f2'), ('ja', 'ja+m3')]


def english_phrase(rng: np.random.Generator) -> str:
    pick = lambda words: words[rng.integers(len(words))]  # noqa: E731
    opener = pick(_EN_OPENERS)
    text = f'{pick(_EN_SUBJECTS)} {pick(_EN_VERBS)} {pick(_EN_OBJECTS)}{pick(_EN_TAILS)}'
    text = f'{opener} {text}' if opener else text[0].upper() + text[1:]
    return text + pick(['.', '.', '!', '?'])


def japanese_phrase(rng: np.random.Generator) -> str:
    pick = lambda words: words[rng.integers(len(words))]  # noqa: E731
    return pick(_JA_OPENERS) + pick(_JA_TOPICS) + pick(_JA_TAILS) + pick(_JA_OBJECTS) + \
        pick(_JA_VERBS) + '。'


@dataclass(frozen=True)
class UtteranceSpec:
    language: str
    voice: str
    phrases: tuple[str, ...]
    pauses_ms: tuple[int, ...]      # after each phrase but the last
    pitch: int                      # espeak-ng -p, 0..99
    speed: int                      # words per minute
    amplitude: int                  # espeak-ng -a, 0..200

    @property
    def ssml(self) -> str:
        parts = []
        for i, phrase in enumerate(self.phrases):
            parts.append(escape(phrase))
            if i < len(self.pauses_ms):
                parts.append(f'<break time="{self.pauses_ms[i]}ms"/>')
        return '<speak>' + ' '.join(parts) + '</speak>'


def draw_utterance(rng: np.random.Generator) -> UtteranceSpec:
    language, voice = VOICES[rng.integers(len(VOICES))]
    count = int(rng.integers(1, 5))
    make = english_phrase if language == 'en' else japanese_phrase
    return UtteranceSpec(
        language, voice, tuple(make(rng) for _ in range(count)),
        tuple(int(rng.integers(250, 1200)) for _ in range(count - 1)),
        pitch=int(rng.integers(20, 80)), speed=int(rng.integers(130, 185)),
        amplitude=int(rng.integers(60, 180)))


def render(spec: UtteranceSpec, path: str | Path) -> Path:
    """espeak-ng -> 22.05 kHz 16-bit mono WAV."""
    if shutil.which('espeak-ng') is None:
        raise RuntimeError('espeak-ng not found: run make setup (or sudo apt-get install espeak-ng)')
    path = Path(path)
    subprocess.run(['espeak-ng', '-m', '-v', spec.voice, '-p', str(spec.pitch), '-s',
                    str(spec.speed), '-a', str(spec.amplitude), '-w', str(path), spec.ssml],
                   check=True, capture_output=True)
    return path
