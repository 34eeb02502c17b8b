"""The live views' terminal mode and key names (spidercal.cli.keys), on a real pseudo-terminal."""

import os
import pty
import termios

import pytest

from spidercal.cli.keys import cbreak, split_keys


def test_split_keys_names_arrows_and_keeps_the_rest():
    assert split_keys("\x1b[Aq\x1bOD \t,") == ["up", "q", "left", " ", "tab", ","]


def test_cbreak_sets_the_mode_and_restores_it_however_the_block_ends():
    main, child = pty.openpty()
    try:
        before = termios.tcgetattr(child)
        assert before[3] & termios.ICANON and not before[3] & termios.NOFLSH
        with pytest.raises(KeyboardInterrupt), cbreak(child):
            now = termios.tcgetattr(child)
            assert not now[3] & (termios.ICANON | termios.ECHO)  # single keys, not echoed
            assert now[3] & termios.ISIG  # Ctrl-C is still a signal
            # … that does not flush the output: a frame being written when it comes could hang for good
            assert now[3] & termios.NOFLSH
            raise KeyboardInterrupt
        assert termios.tcgetattr(child) == before
    finally:
        os.close(main)
        os.close(child)
