% Meta-encoding of feasible status sets (seed, Definition 4.1) over reified status atoms
% ASCII only: asprin (a test dependency) rejects other characters even in comments.
%   _st(Op, Group, Action)   Op in {f, p, o, do}
% The compiler adds, per norm file, the visibility rules _lssv/_stv/_cv/_inv (own status atoms,
% or the state's for actions outside the group) for the operators its literals read, and:
% _act/2 (the domain: group and ground action), _pre/1,
% _fire/5 (rule instances whose body has no status literal), _fss_fire/5, _lss_fire/5 and
% _chk_fire/5 (rule instances with status literals, one copy per part), action-constraint
% violations (_acv/3, _chk_acv/3), effects (_eff_add/2, _eff_del/2) and invariant
% violations now (_ic_now_viol/2) and after conc (_icv/3, _chk_icv/3).
% A "group" is an agent (per-agent mode) or the constant joint (joint mode).

#program base.
#defined done/1.       #defined permitted/1.    #defined forbidden/1.    #defined obligatory/1.
#defined _pre/1.         #defined _fire/5.        #defined _want/1.
#defined _eff_add/2.   #defined _eff_del/2.     #defined _ic_now_viol/2.  #defined _act/2.
_op(f;p;o;do).
% Status atoms of actions outside the group being solved come from the state (docs/semantics.md).
_given(do,A) :- done(A).
_given(p,A)  :- permitted(A).
_given(f,A)  :- forbidden(A).
_given(o,A)  :- obligatory(A).
_grp(G) :- _act(G,_).
_grp(G) :- _want(G).
% The groups a request solves: those asked for, or all. Only they get status atoms.
_solving(G) :- _want(G).
_solving(G) :- _grp(G), not _some_want.
_some_want :- _want(_).
% Condition 8 only applies when the current state satisfies the invariants.
_ic_now_ok :- not _ic_now_viol(_,_).

% ---------------------------------------------------------------- least status set (Algorithm 1)
#program lss.
#defined _lss_fire/5.  #defined _lssv/3.
_lss(O,G,A) :- _fire(_,G,O,A,_).
_lss(O,G,A) :- _lss_fire(_,G,O,A,_).
_lss(p,G,A)  :- _lss(o,G,A).
_lss(do,G,A) :- _lss(o,G,A).
_lss(p,G,A)  :- _lss(do,G,A).
_lss_bot(G,clash(A)) :- _lss(p,G,A), _lss(f,G,A).
_lss_bot(G,nopre(A)) :- _lss(p,G,A), not _pre(A).
% A Do-set violating a denial action constraint also makes the LSS bottom; the solver checks
% that only for groups with no feasible status set (denial constraints are monotone).
% Rule instances behind a bottom (the LSS is not consistent), for its explanation.
_why(_fire(R,G,O,A,V)) :- _fire(R,G,O,A,V), _lss_bot(G,_).
_why(_lss_fire(R,G,O,A,V)) :- _lss_fire(R,G,O,A,V), _lss_bot(G,_).

% ---------------------------------------------------------------- feasible status sets
#program fss.
#defined _fss_fire/5.  #defined _acv/3.  #defined _icv/3.  #defined _stv/3.
{ _st(O,G,A) : _op(O) } :- _act(G,A), _active(G).
:- _st(o,G,A),  not _st(p,G,A).          % (1)
:- _st(o,G,A),  not _st(do,G,A).         % (2)
:- _st(do,G,A), not _st(p,G,A).          % (3)
:- _st(p,G,A),  _st(f,G,A).              % (4)
:- _st(p,G,A),  not _pre(A).             % (5)
_need(R,G,O,A,V) :- _fire(R,G,O,A,V), _active(G).
_need(R,G,O,A,V) :- _fss_fire(R,G,O,A,V).
:- _need(_,G,O,A,_), not _st(O,G,A).      % (6)
% A prohibition of an action outside the domain is derived, never chosen (docs/semantics.md).
_st(f,G,A) :- _need(_,G,f,A,_), not _act(G,A).
:- _acv(_,G,_).                           % (7)
_add(G,X) :- _st(do,G,A), _eff_add(A,X).
_del(G,X) :- _st(do,G,A), _eff_del(A,X).
:- _ic_now_ok, _icv(_,G,_).               % (8)

#program full.
#project _st(O,G,A) : _act(G,A), _op(O).
#show _st/3.

% ---------------------------------------------------------------- concurrent action sets
% X is the Do-projection of a feasible status set iff C = Closure(LSS + {Do a | a in X}) is not
% bottom, Do(C) = X, and X satisfies the action constraints and invariants (docs/semantics.md):
% any FSS with Do-set X contains C, and C satisfies conditions 1-6. So only Do atoms are chosen.
#program cas.
#defined _cas_acv/3.  #defined _cas_icv/3.  #defined _cv/3.
{ _do(G,A) } :- _act(G,A), _active(G), _pre(A), not _lss(f,G,A).
:- _lss(do,G,A), _active(G), not _do(G,A).
:- _cas_acv(_,G,_).
_cas_add(G,X) :- _do(G,A), _eff_add(A,X).
_cas_del(G,X) :- _do(G,A), _eff_del(A,X).
:- _ic_now_ok, _cas_icv(_,G,_).

% With status literals in rule bodies the closure can derive more than the LSS and Do(X).
#program cas_closure.
#defined _cas_fire/5.
_c(do,G,A) :- _do(G,A).
_c(O,G,A)  :- _lss(O,G,A), _active(G).
_c(O,G,A)  :- _cas_fire(_,G,O,A,_).
_c(p,G,A)  :- _c(o,G,A).
_c(do,G,A) :- _c(o,G,A).
_c(p,G,A)  :- _c(do,G,A).
:- _c(do,G,A), not _do(G,A).
:- _c(p,G,A), _c(f,G,A).
:- _c(p,G,A), not _pre(A).

#program cas_project.
#project _do/2.
#show _do/2.

% ---------------------------------------------------------------- candidate Do-sets (no search)
% engine.Program.which_cas: which candidate Do-sets X are CASs. Without status literals in rule
% bodies the closure of LSS + {Do a | a in X} adds only Do a and P a, so X is a CAS iff the LSS
% is not bottom, Do(LSS) is a subset of X, every a in X is in the domain, has its precondition
% and is not forbidden by the LSS, X satisfies the action constraints and conc(X,S) the
% invariants (docs/semantics.md). That is stratified: grounding decides it, no solving.
% Candidates are _xcand(G,K) with actions _xcand_do(G,K,A), or (_single(G)) the empty set and
% every single action of G's domain, keyed by the action itself.
#program cand.
#defined _xcand/2.  #defined _xcand_do/3.  #defined _single/1.  #defined _k_acv/4.  #defined _k_icv/3.
_cbot(G) :- _lss_bot(G,_).
% Single actions: those without a precondition or forbidden by the LSS are no candidates at all.
_cand(G,A) :- _single(G), _act(G,A), _pre(A), not _lss(f,G,A), not _cbot(G).
_cand_do(G,A,A) :- _cand(G,A), _act(G,A).
_cand(G,_empty) :- _single(G), not _cbot(G).
% Explicit candidates _xcand(G,K) with actions _xcand_do(G,K,A).
_xbad(G,K) :- _xcand(G,K), _cbot(G).
_xbad(G,K) :- _xcand_do(G,K,A), _lss(f,G,A).
_xbad(G,K) :- _xcand_do(G,K,A), not _pre(A).
_xbad(G,K) :- _xcand_do(G,K,A), not _act(G,A).
_cand(G,K) :- _xcand(G,K), not _xbad(G,K).
_cand_do(G,K,A) :- _xcand_do(G,K,A), _cand(G,K).
_cbad(G,K) :- _lss(do,G,A), _cand(G,K), not _cand_do(G,K,A).
_cbad(G,K) :- _k_acv(_,G,K,_).
_cbad(G,K) :- _ic_now_ok, _k_icv(_,(G,K),_).
% The CASs are the _cand atoms without a _cbad (read off the grounder: deriving a third atom
% per candidate would cost more than the set difference).
% The compiler adds, with invariants that actions affect, conc per candidate: its "group" is
% the pair (G,K) (_kg), with effects _k_add/_k_del.

% ---------------------------------------------------------------- which groups are solved
% Either one group at a time (an external per group, switched on by the solver) ...
#program one.
#external _active(G) : _solving(G).

% ... or all groups in one enumeration: each model focuses on one group (groups are independent);
% the model focused on _nil (no group active) keeps the program satisfiable when every group is bottom.
#program focus.
1 { _focus(G) : _solving(G), not _lss_bot(G,_) ; _focus(_nil) } 1.
_active(G) :- _focus(G).
#project _focus/1.
#show _focus/1.

% The solver reads the least status sets (_grp, _lss, _lss_bot, _why, and _fire/_lss_fire for
% explanations) off the grounder: they are facts, since the lss part is stratified.

% ---------------------------------------------------------------- checking one status set
#program check.
#defined _in/3.  #defined _chk/1.  #defined _inv/3.  #defined _chk_fire/5.  #defined _chk_acv/3.  #defined _chk_icv/3.
_chk_need(R,G,O,A,V) :- _fire(R,G,O,A,V), _chk(G).
_chk_need(R,G,O,A,V) :- _chk_fire(R,G,O,A,V).
_viol(1,G,A) :- _in(o,G,A),  not _in(p,G,A).
_viol(2,G,A) :- _in(o,G,A),  not _in(do,G,A).
_viol(3,G,A) :- _in(do,G,A), not _in(p,G,A).
_viol(4,G,A) :- _in(p,G,A),  _in(f,G,A).
_viol(5,G,A) :- _in(p,G,A),  not _pre(A).
_viol6(R,G,O,A,V) :- _chk_need(R,G,O,A,V), not _in(O,G,A).
_viol7(C,G,V) :- _chk_acv(C,G,V).
_chk_add(G,X) :- _in(do,G,A), _eff_add(A,X).
_chk_del(G,X) :- _in(do,G,A), _eff_del(A,X).
_viol8(I,G,V) :- _ic_now_ok, _chk_icv(I,G,V).
#show _viol/3.  #show _viol6/5.  #show _viol7/3.  #show _viol8/3.  #show _chk_need/5.

% ---------------------------------------------------------------- Pareto search (engine/pareto.py)
% Objective terms _ot(Name, Group, Weight, Key, Op, Action) come from the compiler; the search adds
% bound constraints over #sum aggregates of them in later program parts (multi-shot).
#program pareto.
#defined _ot/6.
#show _st/3.

% ---------------------------------------------------------------- ground programs for the reference
% engine.Program.ground(): the ground instances the plain-Python reference algorithms work on.
#program ground.
#defined _gi/6.  #defined _gac/4.  #defined _gic/5.  #defined _sat/1.
_univ(A) :- _act(_,A).
_univ(A) :- _given(_,A).
_univ(A) :- _fire(_,_,_,A,_).
_univ(A) :- _gi(_,_,_,A,_,_).
_patom(X) :- _sat(X).
_patom(X) :- _eff_add(_,X).
#show _act/2.  #show _pre/1.  #show _fire/5.  #show _gi/6.  #show _gac/4.  #show _gic/5.
#show _eff_add/2.  #show _eff_del/2.  #show _given/2.  #show _sat/1.
