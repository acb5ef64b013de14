"""The views above the loop: the figure, the animation, the live window and what they draw."""
