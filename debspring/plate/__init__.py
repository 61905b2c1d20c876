"""The card as a 3-D plate that bends and twists (issue 15)."""
