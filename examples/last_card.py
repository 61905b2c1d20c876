"""What stands behind the last card: the reserve (the rest of the deck's front card, held and
pushed back, the default) against the rigid frozen stack alone (the paper's model).

Run: ``python examples/last_card.py`` (about 10 s). Each card of the quick scene's deck of
two ejects against what stands behind it; with the reserve the last card springs as the one
before it, against the frozen stack it ejects some 18 deg lower.
"""

from debspring import card_spring, load_scene

for behind in ("card", "frozen"):
    scene = load_scene("quick").replace(deck={"n_cards": 2, "last_stack": behind})
    result = card_spring(scene)
    print(f'deck.last_stack = "{behind}":')
    for c in result.cards:                       # m/s, degrees from +x
        print(f"  card {c.index + 1} ({c.face}): {c.ejection_speed:.4f} m/s at "
              f"{c.ejection_angle:.2f} deg")
    if result.reserve is not None:
        print(f"  the reserve took {result.reserve.budget.exchange * 1e3:.3f} mJ from the "
              f"last card's release; energy closure {result.energy_closure:.1e}")
