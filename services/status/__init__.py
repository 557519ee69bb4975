"""``goanav status``: the live services of a robot and their health replies."""
