% Reference traces from the composite Lb-DNN code (MIT), under GNU Octave; called by make_traces.py.
%   octave-cli trace.m CODE_DIR WORKDIR K L STEPS
% Copies CODE_DIR/"Two Link" into WORKDIR, adds one line to its DNNSim.m after the Gamma update that
% records norm(Gamma) per step (the code computes it and returns it not), and runs DNNSim for the
% Traditional and Composite laws on WORKDIR/theta0.txt (the code's layout) and WORKDIR/xrand.txt.
args = argv();
code_dir = args{1}; work = args{2}; k = str2double(args{3}); L = str2double(args{4}); steps = str2double(args{5});
src = fullfile(code_dir, 'Two Link');
copyfile(fullfile(src, '*.m'), work);
f = fullfile(work, 'DNNSim.m');
txt = fileread(f);
anchor = 'Gamma=Gamma+step_size*Gammadot;';
assert(numel(strfind(txt, anchor)) == 1);
txt = strrep(txt, anchor, [anchor ' global GN; GN(end+1)=norm(Gamma);']);
fid = fopen(f, 'w'); fprintf(fid, '%s', txt); fclose(fid);
addpath(work);
n = 2;
theta_init = load(fullfile(work, 'theta0.txt'));
xr = load(fullfile(work, 'xrand.txt'));
X_rand = reshape(xr', 4, 1, size(xr, 1));
P = numel(theta_init);
X_init = [-1; 1; 0; 0];
% DNNSim tests Method=="Traditional", a MATLAB string comparison; Octave's == on chars is elementwise
% and needs equal lengths, so the Composite run passes 'Composite' padded to 11 characters (not all equal: false)
for method = {'Traditional', 'Composite'}
  global GN; GN = [];
  [e, DNN_error, u, theta, F] = DNNSim(sprintf('%-11s', method{1}), k, L, n, theta_init, 0.01, steps * 0.01, X_init, 5, 20, 0.0001, ...
                                       eye(P), 5, 10, 20, 10, X_rand);
  tag = fullfile(work, [method{1} '_']);
  dlmwrite([tag 'e.txt'], e', 'precision', '%.17g');
  dlmwrite([tag 'ferr.txt'], DNN_error', 'precision', '%.17g');
  dlmwrite([tag 'u.txt'], u', 'precision', '%.17g');
  dlmwrite([tag 'theta.txt'], theta(:, end), 'precision', '%.17g');
  dlmwrite([tag 'test.txt'], F(1, :)', 'precision', '%.17g');
  if isempty(GN), GN = zeros(0, 1); end
  dlmwrite([tag 'gnorm.txt'], GN(:), 'precision', '%.17g');
end
