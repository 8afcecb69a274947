(Eyelet rows, written for stitchmesh in KnitSpeak: a row of k2tog, yo between rows of
stockinette. Each k2tog and its yarn-over are one face, two loops below and two above.)
Round 1: Knit.
Round 2: *k2tog, yo; rep from *.
Rounds 3 and 4: Knit.
