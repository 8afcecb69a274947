"""The ``label`` stage (paper section 5.1): label every edge of the input mesh wale or course,
separate the faces into knitting rows and give each face its wale direction."""
