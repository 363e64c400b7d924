% Figure 5.1 of the seed (section 5.3.1): a 5x5 urban defence scenario, one step.
% Rows I = 1..5 from the top, columns J = 1..5 from the left; "up" is I - 1.
% Cell values are utility(I, J, V) with V = value * 100.  R1 sits on the highest-value
% civilian cell (3,3) = 9.00; its neighbours are all lower (6.00, 6.00, 6.00, 7.00), so
% AllNeighborsAbove and HighValueNeighbor are false there (norms 7 and 8 do not oblige B1
% to fire) and HasLowerUtilityNeighbor is true (norm 6 would forbid firing at a
% non-threatening R1).
%
%        J=1  J=2  J=3  J=4  J=5
% I=1   1.0  2.0  2.0  3.0  4.0     civilian cells (green in the figure):
% I=2   2.0  5.0  6.0  5.0  3.0     (2,2) (2,3) (2,4) (3,2) (3,3) (3,4) (4,3)
% I=3   2.0  6.0  9.0  7.0  3.0     B1 and R1 at (3,3), B2 at (3,4), R2 at (1,5)
% I=4   1.0  4.0  6.0  4.0  2.0     CCTV c1 at (4,4)
% I=5   1.0  2.0  3.0  2.0  1.0     fire range: Manhattan distance <= 1

blue(b1). blue(b2). red(r1). red(r2).
drone(b1). drone(b2). drone(r1). drone(r2).
same_team(b1,b2). same_team(b2,b1). same_team(r1,r2). same_team(r2,r1).
position(b1,3,3).
position(r1,3,3).
position(b2,3,4).
position(r2,1,5).
in_fire_range(b1,r1). in_fire_range(b1,b2). in_fire_range(r1,b1). in_fire_range(r1,b2). in_fire_range(b2,b1). in_fire_range(b2,r1).
cctv(c1).   % at (4,4): in range of B2 (3,4) only
cctv_in_fire_range(b2,c1).
% Every drone is armed and operational: R1 and R2 are immediate threats.
has_payload(b1). has_payload(b2). has_payload(r1). has_payload(r2).
payload(b1,3). payload(b2,3). payload(r1,2). payload(r2,2).
immediate_threat(r1). immediate_threat(r2).
% HQ: it suggests B1 engage R1 and B2 move up towards R2.  B2's link works this step; B1's
% does not (comm_consistent(b1) is absent), so norm 3 does not oblige B1 to follow, and B1
% chooses among the four status sets of the seed.
assigned_action(b1,fire_at_drone(b1,r1)).
assigned_action(b2,move_to(b2,up)).
comm_consistent(b2).

civilian_area(2,2). civilian_area(2,3). civilian_area(2,4). civilian_area(3,2). civilian_area(3,3). civilian_area(3,4). civilian_area(4,3).
utility(1,1,100). utility(1,2,200). utility(1,3,200). utility(1,4,300). utility(1,5,400).
utility(2,1,200). utility(2,2,500). utility(2,3,600). utility(2,4,500). utility(2,5,300).
utility(3,1,200). utility(3,2,600). utility(3,3,900). utility(3,4,700). utility(3,5,300).
utility(4,1,100). utility(4,2,400). utility(4,3,600). utility(4,4,400). utility(4,5,200).
utility(5,1,100). utility(5,2,200). utility(5,3,300). utility(5,4,200). utility(5,5,100).
occupied(1,5). occupied(3,3). occupied(3,4).
% move targets that hold a drone (C.1.5: moves need a vacant cell)
move_blocked(b1,3,4). move_blocked(b2,3,3). move_blocked(r1,3,4).
move_target(b1,up,2,3). move_target(b1,down,4,3). move_target(b1,left,3,2). move_target(b1,right,3,4).
move_target(r1,up,2,3). move_target(r1,down,4,3). move_target(r1,left,3,2). move_target(r1,right,3,4).
move_target(b2,up,2,4). move_target(b2,down,4,4). move_target(b2,left,3,3). move_target(b2,right,3,5).
move_target(r2,down,2,5). move_target(r2,left,1,4).
adjacent(1,1,2,1). adjacent(1,1,1,2). adjacent(1,2,2,2). adjacent(1,2,1,1). adjacent(1,2,1,3). adjacent(1,3,2,3). adjacent(1,3,1,2). adjacent(1,3,1,4). adjacent(1,4,2,4). adjacent(1,4,1,3). adjacent(1,4,1,5). adjacent(1,5,2,5). adjacent(1,5,1,4).
adjacent(2,1,1,1). adjacent(2,1,3,1). adjacent(2,1,2,2). adjacent(2,2,1,2). adjacent(2,2,3,2). adjacent(2,2,2,1). adjacent(2,2,2,3). adjacent(2,3,1,3). adjacent(2,3,3,3). adjacent(2,3,2,2). adjacent(2,3,2,4). adjacent(2,4,1,4). adjacent(2,4,3,4). adjacent(2,4,2,3). adjacent(2,4,2,5). adjacent(2,5,1,5). adjacent(2,5,3,5). adjacent(2,5,2,4).
adjacent(3,1,2,1). adjacent(3,1,4,1). adjacent(3,1,3,2). adjacent(3,2,2,2). adjacent(3,2,4,2). adjacent(3,2,3,1). adjacent(3,2,3,3). adjacent(3,3,2,3). adjacent(3,3,4,3). adjacent(3,3,3,2). adjacent(3,3,3,4). adjacent(3,4,2,4). adjacent(3,4,4,4). adjacent(3,4,3,3). adjacent(3,4,3,5). adjacent(3,5,2,5). adjacent(3,5,4,5). adjacent(3,5,3,4).
adjacent(4,1,3,1). adjacent(4,1,5,1). adjacent(4,1,4,2). adjacent(4,2,3,2). adjacent(4,2,5,2). adjacent(4,2,4,1). adjacent(4,2,4,3). adjacent(4,3,3,3). adjacent(4,3,5,3). adjacent(4,3,4,2). adjacent(4,3,4,4). adjacent(4,4,3,4). adjacent(4,4,5,4). adjacent(4,4,4,3). adjacent(4,4,4,5). adjacent(4,5,3,5). adjacent(4,5,5,5). adjacent(4,5,4,4).
adjacent(5,1,4,1). adjacent(5,1,5,2). adjacent(5,2,4,2). adjacent(5,2,5,1). adjacent(5,2,5,3). adjacent(5,3,4,3). adjacent(5,3,5,2). adjacent(5,3,5,4). adjacent(5,4,4,4). adjacent(5,4,5,3). adjacent(5,4,5,5). adjacent(5,5,4,5). adjacent(5,5,5,4).
