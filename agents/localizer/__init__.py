"""The learned localizer of a blind guide (``--localizer learned:DIR``): a graph network over the house
that scores where the navigator is from the dialog, trained in game-play (``gameplay train localizer``)."""
