% Meta-encoding of feasible status sets (seed, Definition 4.1) over reified status atoms
%   _st(Op, Group, Action)   Op in {f, p, o, do}
% The compiler adds, per norm file: _dom/2 (domain), _act/2 (group of each action), _pre/1,
% _fire/5 (rule instances whose body has no status literal), _fss_fire/5, _lss_fire/5 and
% _chk_fire/5 (rule instances with status literals, one copy per part), action-constraint
% violations (_acv/3, _lss_acv/3, _chk_acv/3), effects (_eff_add/2, _eff_del/2) and invariant
% violations now (_ic_now_viol/2) and after conc (_icv/3, _chk_icv/3).
% A "group" is an agent (per-agent mode) or the constant joint (joint mode).

#program base.
#defined done/1.       #defined permitted/1.    #defined forbidden/1.    #defined obligatory/1.
#defined _dom/2.       #defined _pre/1.         #defined _fire/5.        #defined _want/1.
#defined _eff_add/2.   #defined _eff_del/2.     #defined _ic_now_viol/2.
_op(f;p;o;do).
% Status atoms of actions outside the group being solved come from the state (docs/semantics.md).
_given(do,A) :- done(A).
_given(p,A)  :- permitted(A).
_given(f,A)  :- forbidden(A).
_given(o,A)  :- obligatory(A).
_grp(G) :- _act(G,_).
_grp(G) :- _want(G).
% Condition 8 only applies when the current state satisfies the invariants.
_ic_now_ok :- not _ic_now_viol(_,_).

% ---------------------------------------------------------------- least status set (Algorithm 1)
#program lss.
#defined _lss_fire/5.  #defined _lss_acv/3.
_lss(O,G,A) :- _fire(_,G,O,A,_).
_lss(O,G,A) :- _lss_fire(_,G,O,A,_).
_lss(p,G,A)  :- _lss(o,G,A).
_lss(do,G,A) :- _lss(o,G,A).
_lss(p,G,A)  :- _lss(do,G,A).
_lssv(O,G,A) :- _lss(O,G,A).
_lssv(O,G,A) :- _given(O,A), _grp(G), not _act(G,A).
_lss_bot(G,clash(A)) :- _lss(p,G,A), _lss(f,G,A).
_lss_bot(G,nopre(A)) :- _lss(p,G,A), not _pre(A).
_lss_bot(G,ac(C,V))  :- _lss_acv(C,G,V).

% ---------------------------------------------------------------- feasible status sets
#program fss.
#defined _fss_fire/5.  #defined _acv/3.  #defined _icv/3.
#external _active(G) : _grp(G).
{ _st(O,G,A) : _op(O) } :- _act(G,A), _active(G).
:- _st(o,G,A),  not _st(p,G,A).          % (1)
:- _st(o,G,A),  not _st(do,G,A).         % (2)
:- _st(do,G,A), not _st(p,G,A).          % (3)
:- _st(p,G,A),  _st(f,G,A).              % (4)
:- _st(p,G,A),  not _pre(A).             % (5)
_stv(O,G,A) :- _st(O,G,A).
_stv(O,G,A) :- _given(O,A), _active(G), not _act(G,A).
_need(R,G,O,A,V) :- _fire(R,G,O,A,V), _active(G).
_need(R,G,O,A,V) :- _fss_fire(R,G,O,A,V).
:- _need(_,G,O,A,_), not _st(O,G,A).      % (6)
% A prohibition of an action outside the domain is derived, never chosen (docs/semantics.md).
_st(f,G,A) :- _need(_,G,f,A,_), not _act(G,A).
:- _acv(_,G,_).                           % (7)
_add(G,X) :- _st(do,G,A), _eff_add(A,X).
_del(G,X) :- _st(do,G,A), _eff_del(A,X).
:- _ic_now_ok, _icv(_,G,_).               % (8)

#program cas.
#project _st(do,G,A) : _act(G,A).
#show _st(do,G,A) : _st(do,G,A).

#program full.
#project _st(O,G,A) : _act(G,A), _op(O).
#show _st/3.

% ---------------------------------------------------------------- checking one status set
#program check.
#defined _in/3.  #defined _chk/1.  #defined _chk_fire/5.  #defined _chk_acv/3.  #defined _chk_icv/3.
_inv(O,G,A) :- _in(O,G,A).
_inv(O,G,A) :- _given(O,A), _chk(G), not _act(G,A).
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
#show _viol/3.  #show _viol6/5.  #show _viol7/3.  #show _viol8/3.  #show _chk_need/5.  #show _ic_now_ok/0.
