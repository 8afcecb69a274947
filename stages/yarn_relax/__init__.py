"""yarn-relax: physically based relaxation of the yarns (paper 6.3)."""
