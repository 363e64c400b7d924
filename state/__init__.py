"""STATE: threat-conditioned trajectory synthesis (dissertation chapter 3). Not built yet: no issue asks for it so far."""
