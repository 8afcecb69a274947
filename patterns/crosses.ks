(Crosses, written for stitchmesh in KnitSpeak: slipped crosses, purled 1/1 crosses and the
1/2 and 2/1 crosses between purl columns; a multiple of 14 stitches. In each A/B cross the A
stitches pass in front; a slipped cross slips them, a purled one purls the B behind.)
Round 1: *p1, 1/1 LSC, p1, 1/1 RSC, p1, 1/2 LC, p1, 2/1 RC; rep from *.
Round 2: *p1, k2, p1, k2, p1, k3, p1, k3; rep from *.
Round 3: *p1, 1/1 LPC, p1, 1/1 RPC, p1, 2/1 LPC, p1, 1/2 RPC; rep from *.
Round 4: *p1, k2, p1, k2, p1, k3, p1, k3; rep from *.
