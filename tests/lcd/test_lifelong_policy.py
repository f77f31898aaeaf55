"""The fixed admission policies: one table (lcd.lifelong.policy.FIXED_POLICIES) and the old names."""

from types import SimpleNamespace

import numpy as np
import pytest

from lcd.lifelong import (
    FIXED_POLICIES,
    RENAMED,
    PolicyContext,
    admit_none,
    current_name,
    paper_policy,
    paper_policy_without_filter,
    renamed_note,
)

CTX = PolicyContext(2, "group2", {}, 0.0, np.zeros(0))


@pytest.mark.parametrize(
    ("policy", "name", "admit", "filter_generic"),
    [
        (paper_policy, "paper", True, True),
        (paper_policy_without_filter, "paper-no-filter", True, False),
        (admit_none, "generic-only", False, False),
    ],
)
def test_the_fixed_policies_admit_filter_and_record_their_names(policy, name, admit, filter_generic):
    assert FIXED_POLICIES[name] is policy
    a = policy(SimpleNamespace(candidates=(object(),) * 3), CTX)
    assert a.admit.dtype == np.bool_ and a.admit.tolist() == [admit] * 3
    assert (a.filter_generic, a.policy) == (filter_generic, name)
    assert policy(SimpleNamespace(candidates=()), CTX).admit.shape == (0,)


def test_old_names_map_to_current_ones_and_are_noted():
    assert set(RENAMED.values()) <= set(FIXED_POLICIES)
    assert [current_name(n) for n in ("proposed", "proposed_no_filter", "none", "oracle")] == [
        "paper", "paper-no-filter", "generic-only", "oracle"]  # fmt: skip
    assert renamed_note(["generic", "paper"]) is None
    note = renamed_note(["proposed", "generic", "proposed"])
    assert note == "deprecated name: 'proposed' is now 'paper' (still accepted for now)"
    assert "\n" not in (renamed_note(RENAMED) or "")
