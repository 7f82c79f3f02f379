% lbexp: run the authors' DNN_func and RDNN_func (their code, unmodified, on the path) for N Euler
% steps on fixed weights and log what lbexp compares; for the dropout arm, also the masks RDNN_func
% drew, replayed from the generator state it started from (randperm is its only random call).
% Usage: octave-cli trace.m CODE_DIR WEIGHTS_TXT OUT_DIR N     (make_traces.py runs it)
args = argv();
codedir = args{1}; wfile = args{2}; outdir = args{3}; N = str2num(args{4});
addpath(codedir);
if !exist("rms")                 % Octave 7 lacks rms; the functions called here do not use it
  rms = @(v) sqrt(mean(v.^2));
end
vecV = load(wfile);
step_size = 0.01; simtime = N * step_size; x0 = [5; 1; -5; 1; 3];
ke = 15; ks = 0.001; Gamma = 100; thresh = 2; r = 20;
s = 5; k = 25; L = 10; L_in = s; L_out = s; L_vec = (L_out + L_in + (k - 1) * L) * L;

[e, ftilde, u, V, x] = DNN_func(k, L, s, "tanh", L_in, L_out, L_vec, vecV, step_size, simtime, x0, ke, ks, Gamma);
dlmwrite(fullfile(outdir, "dnn_x.txt"), x', "precision", "%.17g");
dlmwrite(fullfile(outdir, "dnn_u.txt"), u', "precision", "%.17g");
dlmwrite(fullfile(outdir, "dnn_ftilde.txt"), ftilde', "precision", "%.17g");
dlmwrite(fullfile(outdir, "dnn_theta_norm.txt"), sqrt(sum(V(:, 2:end).^2, 1))', "precision", "%.17g");
dlmwrite(fullfile(outdir, "dnn_theta_final.txt"), V(:, end), "precision", "%.17g");

rand("state", 1);
st = rand("state");
[e, ftilde, u, V, x] = RDNN_func(k, L, s, thresh, r, "tanh", L_in, L_out, L_vec, vecV, step_size, simtime, x0, ke, ks, Gamma);
dlmwrite(fullfile(outdir, "rdnn_x.txt"), x', "precision", "%.17g");
dlmwrite(fullfile(outdir, "rdnn_u.txt"), u', "precision", "%.17g");
dlmwrite(fullfile(outdir, "rdnn_ftilde.txt"), ftilde', "precision", "%.17g");
dlmwrite(fullfile(outdir, "rdnn_theta_norm.txt"), sqrt(sum(V(:, 2:end).^2, 1))', "precision", "%.17g");
dlmwrite(fullfile(outdir, "rdnn_theta_final.txt"), V(:, end), "precision", "%.17g");

% the masks in force at each step, by RDNN_func's own counter logic (its lines 21-43 and 82-87):
% one row per step, k * L entries (hidden layer by hidden layer)
rand("state", st);
n = [s + 1, repmat(3, 1, 25)];
R = ones(k, L); counter = 0; M = zeros(N, k * L);
for i = 1:N
  counter = counter + 1; t = (i - 1) * step_size;
  if t < thresh
    if counter > r
      R = zeros(k, L);
      for j = 2:k + 1
        R(j - 1, randperm(L, n(j))) = 1;
      end
    end
  else
    R = ones(k, L);
  end
  M(i, :) = reshape(R', 1, []);
  if counter > r && t < thresh
    counter = 0; R = zeros(k, L);
  end
end
dlmwrite(fullfile(outdir, "rdnn_masks.txt"), M, "precision", "%d");

% the Jacobians blockgrads_DNN.m and blockgrads_RDNN.m compute at one point, on unsaturated weights
% (WEIGHTS_TXT's second file, small_weights.txt beside it) and, for RDNN, the masks of
% small_masks.txt: where the slope point matters, which it does not at U[0, 10) (all saturated)
small = load(fullfile(fileparts(wfile), "small_weights.txt"));
eta = [0.3; -0.2; 0.5; 0.1; -0.4];
[Lam, Phi] = blockgrads_DNN("tanh", small, eta, k, L, L_in, L_out);
dlmwrite(fullfile(outdir, "small_dnn_lambdas.txt"), Lam, "precision", "%.17g");
dlmwrite(fullfile(outdir, "small_dnn_phi.txt"), Phi, "precision", "%.17g");
Ms = load(fullfile(fileparts(wfile), "small_masks.txt"));    % k rows of L
Rs = cell(1, k + 1); Rs{1} = eye(s);
for j = 2:k + 1
  Rs{j} = diag(Ms(j - 1, :));
end
[Lam, Phi] = blockgrads_RDNN("tanh", Rs, small, eta, k, L, L_in, L_out);
dlmwrite(fullfile(outdir, "small_rdnn_lambdas.txt"), Lam, "precision", "%.17g");
dlmwrite(fullfile(outdir, "small_rdnn_phi.txt"), Phi, "precision", "%.17g");
