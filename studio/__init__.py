"""The Cheetah Jump Studio web app (viser) and the ``cheetah-jump`` command line."""
