"""Property test of the revoked-key list (hypothesis; skipped in the robot venv, which has none)."""

from __future__ import annotations

import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from shared.minisign import SecretKey, load_revoked  # noqa: E402
from tests.shared.test_minisign_mutants import SEED, write_revoked  # noqa: E402


@given(
    key_ids=st.lists(st.binary(min_size=8, max_size=8), max_size=4),
    lower=st.booleans(),
    comment=st.text(alphabet="abc #\t", max_size=12),
)
@settings(max_examples=40, deadline=None)
def test_any_key_id_as_minisign_prints_it_is_read_back(
    tmp_path_factory: pytest.TempPathFactory, key_ids: list[bytes], lower: bool, comment: str
) -> None:
    directory = tmp_path_factory.mktemp("revoked")
    lines = []
    for key_id in key_ids:
        word = SecretKey(key_id=key_id, seed=SEED).key_id_hex
        lines.append(f"{word.lower() if lower else word} #{comment}")
    write_revoked(directory, "\n".join(lines) + "\n")
    assert load_revoked(directory) == frozenset(key_ids)
