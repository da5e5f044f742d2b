"""magaisil.seeding, the pieces below the optimiser (SeedAdam and per-seed clipping are tested against torch
in tests/test_seed_batching.py): named random streams, seed-major views and slices, the seed scope and
aligned operands."""

from __future__ import annotations

import pytest
import torch
from torch import nn

from magaisil.seeding import (
    ALIGNMENT,
    aligned_input,
    aligned_output,
    derived_seed,
    generators,
    load_slice,
    only_seeds,
    seed_slice,
    seed_view,
    seeds_in_scope,
    slice_state,
)


def test_a_named_stream_seed_is_fixed_by_seed_and_name_alone() -> None:
    """Pinned values: changing the derivation would silently change every committed run's random streams."""
    assert derived_seed(0, "actions") == 1154107203177921955
    assert derived_seed(1, "actions") == 784135310632457923
    assert derived_seed(0, "minibatches") == 3391906960832043428
    assert all(0 <= derived_seed(s, "x") < 2**63 for s in range(20))
    # seed 1's generator in a batch of [0, 1] draws what it draws alone: independent of S and of order
    batch = [torch.randint(0, 1000, (3,), generator=g).tolist() for g in generators([0, 1], "actions")]
    alone = torch.randint(0, 1000, (3,), generator=generators([1], "actions")[0]).tolist()
    assert batch == [[171, 154, 13], [949, 65, 383]] and batch[1] == alone


def test_seed_view_and_slice_follow_the_seed_major_layout() -> None:
    """Seed k owns rows [k * u, (k + 1) * u); a slice is a copy in the solo (S = 1) layout."""
    t = torch.arange(12.0).view(6, 2)  # 3 seeds of 2 rows each
    assert seed_view(t, 3).shape == (3, 2, 2) and seed_view(t, 3).data_ptr() == t.data_ptr()
    one = seed_slice(t, 1, 3)
    assert one.tolist() == [[4.0, 5.0], [6.0, 7.0]]
    one += 100
    assert t[2, 0] == 4.0  # a copy: the stacked tensor is untouched
    with pytest.raises(ValueError, match="leading dim divisible by 4, got \\(6, 2\\)"):
        seed_view(t, 4)
    with pytest.raises(ValueError, match="divisible by 2, got \\(\\)"):
        seed_view(torch.tensor(1.0), 2)


def test_a_seeds_state_slices_out_and_loads_back_into_its_rows() -> None:
    """slice_state is what a solo run of that seed saves; load_slice writes it into that seed's rows only."""
    torch.manual_seed(0)
    stacked = nn.Linear(3, 4 * 2)  # 2 seeds of 4 output rows
    stacked.register_buffer("count", torch.tensor([3.0, 5.0]))  # one per seed
    before = {k: v.clone() for k, v in stacked.state_dict().items()}
    state = slice_state(stacked.state_dict(), 1, 2)
    assert state["weight"].shape == (4, 3) and state["count"].tolist() == [5.0]
    torch.testing.assert_close(state["bias"], before["bias"][4:])
    replaced = {k: torch.full_like(v, 7.0) for k, v in state.items()}
    load_slice(stacked, replaced, 0, 2)
    after = stacked.state_dict()
    assert (after["weight"][:4] == 7.0).all() and after["count"].tolist() == [7.0, 5.0]
    torch.testing.assert_close(after["weight"][4:], before["weight"][4:])  # seed 1 untouched
    with pytest.raises(KeyError, match=r"keys \['count'\]"):
        load_slice(stacked, {k: v for k, v in state.items() if k != "count"}, 0, 2)


def test_only_seeds_scopes_the_stacked_modules_and_nests() -> None:
    assert seeds_in_scope(3) == [0, 1, 2]
    with only_seeds([2, 0]):
        assert seeds_in_scope(3) == [2, 0]
        with only_seeds([1]):
            assert seeds_in_scope(3) == [1]
        assert seeds_in_scope(3) == [2, 0]
        with pytest.raises(ValueError, match=r"only_seeds\(2, 0\) on a module of 2 seeds"):
            seeds_in_scope(2)
    assert seeds_in_scope(3) == [0, 1, 2]


def test_aligned_operands_are_copied_only_when_needed() -> None:
    """A seed's rows at a 4-byte offset are copied into aligned memory; an aligned tensor is passed as is,
    and the gradient behind aligned_output comes back contiguous and aligned, with the same values."""
    base = torch.arange(17.0)
    offset = base[1:]  # 4 bytes past an aligned start
    assert offset.data_ptr() % ALIGNMENT != 0
    copied = aligned_input(offset)
    assert copied.data_ptr() % ALIGNMENT == 0 and torch.equal(copied, offset)
    aligned = torch.zeros(8)
    assert aligned_input(aligned) is aligned
    x = torch.ones(4, 3, requires_grad=True)
    z = x * 2.0
    y = aligned_output(z)
    assert y is z  # no new node: a hook on the tensor itself
    seen: list[torch.Tensor] = []
    z.register_hook(seen.append)  # after aligned_output's hook: the gradient it hands on to z's producer
    (y.t() * torch.arange(4.0)).sum().backward()  # upstream: a transposed gradient
    assert seen[0].is_contiguous() and seen[0].data_ptr() % ALIGNMENT == 0
    assert seen[0].tolist() == [[0.0] * 3, [1.0] * 3, [2.0] * 3, [3.0] * 3]
    assert x.grad.tolist() == [[0.0] * 3, [2.0] * 3, [4.0] * 3, [6.0] * 3]
