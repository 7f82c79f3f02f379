% lbexp: a text that compares with == as a MATLAB string does (whole-text equality). DNNSim.m tests
% Arch == "Res" and Arch == "Mono"; Octave's double-quoted text is a char array, whose == compares
% element by element and fails on lengths that differ ("Ful" against "Mono").
classdef mstr
  properties
    s
  end
  methods
    function obj = mstr(s)
      obj.s = s;
    end
    function r = eq(a, b)
      r = strcmp(a.s, b);
    end
  end
end
