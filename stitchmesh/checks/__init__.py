"""Checks of a scene's yarns that share no code with the stages that made them (yarn-gen,
yarn-relax, the pull-through detector, the contact model): continuity, the deepest
penetration, and the crossing-sign pull-through check between the generated and the relaxed
state. ``python -m stitchmesh.checks build/<scene>`` runs them on a built scene."""
