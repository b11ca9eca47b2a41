"""The guided actions (docs/model.md, "Actions"), by index."""

MOVE, WAIT, BACK, REPLAN = range(4)
GUIDED_ACTIONS = ("Move", "Wait", "Back", "Replan")
