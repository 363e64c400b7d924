% Example 4.2 of the seed (section 4.4.5) over the single-step vocabulary of highway.norms:
% the initial state S_0 of section 4.3.1 (Figure 4.1), time argument dropped.
%
%   car     at     speed  dest        exits: (4,4) -> A, B    (4,8) -> B
%   red     (1,1)  2      B
%   green   (2,2)  1      A
%   orange  (3,2)  1      B
%
% No car has received a request (no done(req(...)) facts).

car_colour(red, red). car_colour(green, green). car_colour(orange, orange).
at(red, 1, 1).  speed(red, 2).    dest(red, b).
at(green, 2, 2). speed(green, 1).  dest(green, a).
at(orange, 3, 2). speed(orange, 1). dest(orange, b).
exit_at(4, a). exit_at(4, b). exit_at(8, b).
lanes(3).
