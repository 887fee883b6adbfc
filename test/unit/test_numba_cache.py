"""numba's cache as the project keeps it: a stale compiled function is dropped, and two
checkouts that share ``NUMBA_CACHE_DIR`` keep their own caches."""
from __future__ import annotations

import subprocess
import sys
import textwrap

import numba

from formation_control.core._jit import drop_stale_cache, numba_cache_subdir


def test_the_cache_directory_is_the_one_numba_writes(tmp_path):
    """numba_cache_subdir names the directory numba itself fills for a module's functions."""
    source = tmp_path / 'checkout' / 'hot_path' / 'tiny.py'
    source.parent.mkdir(parents=True)
    source.write_text(textwrap.dedent('''
        from numba import njit

        @njit(cache=True)
        def twice(x):
            return 2.0 * x
    '''))
    cache = tmp_path / 'cache'
    subprocess.run([sys.executable, '-c', 'import tiny; assert tiny.twice(2.0) == 4.0'],
                   cwd=source.parent, check=True, timeout=120,
                   env={'NUMBA_CACHE_DIR': str(cache), 'PATH': '/usr/bin:/bin'})
    assert list((cache / numba_cache_subdir(str(source))).glob('tiny.twice-*.nbi'))


def test_two_checkouts_sharing_a_cache_keep_their_own(tmp_path, monkeypatch):
    """The stamp and the files dropped are those of the checkout's own directory: another
    checkout's cache (another version of the sources) survives, and a checkout whose sources
    did not change keeps its files."""
    cache = tmp_path / 'cache'
    monkeypatch.setattr(numba.config, 'CACHE_DIR', str(cache))
    modules = [tmp_path / name / 'hot_path' / 'compiled.py' for name in ('a', 'b')]
    files = [cache / numba_cache_subdir(str(m)) / 'robot_path.step-25.py311.nbi'
             for m in modules]
    for f in files:
        f.parent.mkdir(parents=True)
    files[1].write_text('b')
    drop_stale_cache(str(modules[1]), 'robot_path.', ['floating.py'])   # b's first start
    files[1].write_text('b')                                            # b compiles
    files[0].write_text('a')
    drop_stale_cache(str(modules[0]), 'robot_path.', ['floating.py'])   # a's first start
    assert not files[0].exists()              # a had no stamp: its files were dropped
    assert files[1].read_text() == 'b'        # b's survived a's start
    files[0].write_text('a')                  # a compiles
    drop_stale_cache(str(modules[1]), 'robot_path.', ['floating.py'])   # b starts again
    drop_stale_cache(str(modules[0]), 'robot_path.', ['floating.py'])   # a starts again
    assert files[0].read_text() == 'a' and files[1].read_text() == 'b'
    drop_stale_cache(str(modules[0]), 'robot_path.', ['control/kinematics.py'])
    assert not files[0].exists() and files[1].exists()     # a's sources changed: dropped
