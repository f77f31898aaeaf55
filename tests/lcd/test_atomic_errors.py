"""A failed durable write names its file: the kernel's error for a failed write() or fsync() names none."""

from __future__ import annotations

import subprocess
import sys
import textwrap

CODE = """
import resource, signal, sys
from lcd.atomic import write_text_atomic
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # past the size limit write() fails with EFBIG instead
resource.setrlimit(resource.RLIMIT_FSIZE, (16, 16))
try:
    write_text_atomic(sys.argv[1], "x" * 4096)
except OSError as exc:
    print(exc.errno, exc.filename, exc.__cause__ is not None)
"""


def test_a_write_that_fails_half_way_names_the_file_and_leaves_no_temporary(tmp_path):
    target = tmp_path / "run.json"
    out = subprocess.run([sys.executable, "-c", textwrap.dedent(CODE), str(target)],
                         capture_output=True, text=True, timeout=120, check=True)  # fmt: skip
    import errno

    assert out.stdout.split() == [str(errno.EFBIG), str(target), "True"]
    assert list(tmp_path.iterdir()) == []  # neither the file nor its temporary
